"""Resource limits on every input: sizes and depths that would exhaust memory or time are an
:class:`~amgen.errors.AmgenInputError` (exit 2) before anything is allocated or written.

The values are documented in the README (section "Limits"); tests check each one.
"""

from __future__ import annotations

import json
import os

from amgen.errors import AmgenInputError

MAX_JSON_BYTES = 64 * 1024 * 1024  # amgen eval --input
MAX_JSON_DEPTH = 16  # the contract needs 4: {"states": [{"q": [...]}]}
MAX_STATES = 100_000  # states of one amgen eval request
MAX_TOML_BYTES = 1024 * 1024  # descriptions, scenarios, parameter files
MAX_LOG_BYTES = 1024 * 1024 * 1024  # a log CSV
MAX_LOG_ROWS = 2_000_000  # samples of a log
MAX_STEPS = 1_000_000  # control instants of a simulation / excitation (duration / T0)
MAX_SUBSTEPS = 1_000  # RK4 substeps per control period
MAX_INTEGRATION_STEPS = 50_000_000  # instants x substeps of one run
# terms of the polynomials one expansion of the derivation holds (its intermediate ones included),
# and term pairs of one product or power: 4x what the largest chain arm measured needs (7 joints,
# axes y, x: 509,804 terms held, 17,338 pairs, 310 MB peak); about 0.6 kB a term there, 1.3 kB
# in a real arm's ring of 127 generators (so101). hextilt imported with --no-snap was refused at
# 1.3 GB after 54 s while its Christoffel symbols' trees were expanded; formed in the ring, it
# needs less and is generated (142 s, 2.4 GB in use; 2026-12-24). A chain of 10 joints needed
# more before that (refused after 189 s at 1.2 GB; 447 s and 3.0 GB unlimited; not measured
# since): the environment variable raises the limit (polynomial_terms)
MAX_POLYNOMIAL_TERMS = 2_000_000
POLYNOMIAL_TERMS_VARIABLE = "AMGEN_MAX_POLYNOMIAL_TERMS"
# bytes that the symbolic work (derivation and CSE, its workers included) may hold, sampled by
# amgen.memory: this fraction of the memory available when it starts, or the environment's MiB
MEMORY_FRACTION = 0.8
MEMORY_VARIABLE = "AMGEN_MAX_MEMORY_MB"
# expressions in scenarios: amgen.control.references.MAX_EXPRESSION_LENGTH (500 characters),
# MAX_EXPRESSION_NODES (200 syntax nodes) and MAX_EXPRESSION_DEPTH (32 levels)


def polynomial_terms() -> int:
    """:data:`MAX_POLYNOMIAL_TERMS`, or the positive integer in ``$AMGEN_MAX_POLYNOMIAL_TERMS``."""
    terms = _positive_integer(POLYNOMIAL_TERMS_VARIABLE, "a number of terms")
    return MAX_POLYNOMIAL_TERMS if terms is None else terms


def memory_budget(available: int | None) -> tuple[int, str]:
    """The bytes the symbolic work may hold and where that figure comes from: the positive integer
    of MiB in ``$AMGEN_MAX_MEMORY_MB``, or :data:`MEMORY_FRACTION` of ``available`` (the bytes
    the kernel can give without swapping, ``MemAvailable``; None: unknown, no budget)."""
    mib = _positive_integer(MEMORY_VARIABLE, "a number of MiB")
    if mib is not None:
        return mib * 2**20, f"${MEMORY_VARIABLE}"
    if available is None:
        return 2**63, "the memory available is unknown"
    return int(MEMORY_FRACTION * available), (
        f"{MEMORY_FRACTION:.0%} of the {available / 2**20:.0f} MiB available when the work "
        f"started; ${MEMORY_VARIABLE} sets it"
    )


def _positive_integer(variable: str, unit: str) -> int | None:
    """The positive integer in the environment variable (None when it is not set)."""
    text = os.environ.get(variable)
    if text is None:
        return None
    if not text.strip().isdecimal() or int(text) < 1:
        raise AmgenInputError(f"{variable}={text!r}: must be a positive integer ({unit})")
    return int(text)


def check_size(source: str, size: int, limit: int, what: str) -> None:
    if size > limit:
        raise AmgenInputError(f"{source}: {what} is {size} bytes, more than the limit of {limit}")


def depth(value) -> int:
    """Nesting depth of a parsed JSON value (iterative: no recursion limit)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(item, dict):
            stack.extend((v, d + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, d + 1) for v in item)
    return deepest


def _bracket_depth(text: str) -> int:
    """Maximum nesting of [ and { outside strings (before parsing, so json never recurses deep)."""
    deepest = level = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            level += 1
            if level > deepest:
                deepest = level
                if deepest > MAX_JSON_DEPTH:
                    return deepest
        elif ch in "]}":
            level -= 1
    return deepest


def _reject_constant(name):
    raise ValueError(f"{name} is not a number JSON allows")


def load_json(text: str, source: str):
    """Strict JSON within the limits: no NaN/Infinity tokens, at most MAX_JSON_BYTES and
    MAX_JSON_DEPTH levels; every problem names the source."""
    check_size(source, len(text.encode("utf-8", "surrogatepass")), MAX_JSON_BYTES, "the JSON text")
    if _bracket_depth(text) > MAX_JSON_DEPTH:
        raise AmgenInputError(
            f"{source}: JSON nested deeper than the limit of {MAX_JSON_DEPTH} levels"
        )
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, ValueError) as exc:
        raise AmgenInputError(f"{source}: not valid JSON: {exc}") from None
    except RecursionError:  # unreachable after the depth check; kept as a second line
        raise AmgenInputError(f"{source}: JSON nested too deeply") from None


def check_steps(where: str, duration: float, T0: float, substeps: int = 1) -> int:
    """Number of control instants of a run of ``duration`` at period ``T0``, or an error before
    anything is allocated when it exceeds MAX_STEPS (or MAX_INTEGRATION_STEPS with substeps)."""
    ratio = duration / T0
    if not ratio < MAX_STEPS:
        raise AmgenInputError(
            f"{where}: duration / T0 = {ratio:.3g} control instants, more than "
            f"the limit of {MAX_STEPS}"
        )
    steps = int(round(ratio)) + 1
    if steps * substeps > MAX_INTEGRATION_STEPS:
        raise AmgenInputError(
            f"{where}: {steps} instants x {substeps} substeps = "
            f"{steps * substeps} RK4 steps, more than the limit of "
            f"{MAX_INTEGRATION_STEPS}"
        )
    return steps


def read_toml(path, error=None):
    """A TOML file within MAX_TOML_BYTES, parsed; ``error(path, key, problem)`` builds the
    exception (default AmgenInputError with ``<path>: <problem>``)."""
    import tomllib
    from pathlib import Path

    path = Path(path)

    def fail(problem):
        if error is not None:
            return error(path, "", problem)
        return AmgenInputError(f"{path}: {problem}")

    try:
        size = path.stat().st_size
        if size > MAX_TOML_BYTES:
            raise fail(f"{size} bytes, more than the limit of {MAX_TOML_BYTES} for a TOML file")
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(f"cannot read file: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise fail(f"not valid TOML: {exc}") from None
    except RecursionError:
        raise fail("not valid TOML: nested too deeply") from None
