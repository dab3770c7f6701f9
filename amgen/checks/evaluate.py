"""``amgen eval``: evaluate the model at given states with any backend (a fixed JSON contract).

Input  ``{"params": {...}, "states": [{"q": [...], "mu": [...]}, ...]}`` (params optional; any
parameter left out takes its default). Output ``{"params": {...all values used...},
"results": [{"xi", "J", "T", "T_dot", "Mbar", "Cbar", "gbar", "M", "C", "g"}, ...]}`` with
matrices as row-major nested lists, Cbar evaluated at q_dot = T(q) mu and C at mu.
"""

from __future__ import annotations

import math

from amgen.checks.backends import EVAL_KEYS, backend
from amgen.errors import AmgenInputError
from amgen.limits import MAX_STATES, load_json
from amgen.model.description import RobotDescription
from amgen.model.parameters import resolve_parameters


def read_request(spec: str) -> tuple[str, str]:
    """(text, source name) of a request file, or of stdin for ``-``."""
    import sys
    from pathlib import Path

    from amgen.limits import MAX_JSON_BYTES, check_size

    source = "<stdin>" if spec == "-" else spec
    try:
        if spec == "-":
            text = sys.stdin.read(MAX_JSON_BYTES + 1)
        else:
            check_size(source, Path(spec).stat().st_size, MAX_JSON_BYTES, "the file")
            text = Path(spec).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise AmgenInputError(f"{source}: cannot read: {exc}") from None
    return text, source


IDENTIFIED_NOTE = (
    "with identified parameters Mbar, Cbar and gbar are left out: identification "
    "determines M, C, g (theta = c(p) / Gp), not the absolute scale of the "
    "joint-space model"
)


def parse_json(text: str, source: str):
    """Strict JSON: no NaN/Infinity tokens, size and depth limits (amgen.limits); errors name
    the source and position."""
    return load_json(text, source)


def _vector(value, n: int, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise AmgenInputError(f"{where}: must be a list of {n} numbers")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise AmgenInputError(f"{where}[{i}]: must be a finite number, got {v!r}")
        out.append(float(v))
    return out


def parse_request(data, desc: RobotDescription, source: str):
    """Validated ``(parameter values, [(q, mu), ...])`` from a parsed request."""
    if not isinstance(data, dict):
        raise AmgenInputError(
            f'{source}: must be a JSON object with "states" (and optional "params")'
        )
    unknown = sorted(set(data) - {"params", "states"})
    if unknown:
        raise AmgenInputError(f"{source}: unknown key {unknown[0]!r} (allowed: params, states)")
    values = resolve_parameters(desc, data.get("params", {}), f"{source}: params")
    states = data.get("states")
    if not isinstance(states, list) or not states:
        raise AmgenInputError(
            f'{source}: "states" must be a non-empty list of {{"q": [...], "mu": [...]}}'
        )
    if len(states) > MAX_STATES:
        raise AmgenInputError(
            f'{source}: "states": {len(states)} states, more than the limit '
            f"of {MAX_STATES} per request"
        )
    parsed = []
    for i, state in enumerate(states):
        where = f"{source}: states[{i}]"
        if not isinstance(state, dict) or set(state) != {"q", "mu"}:
            raise AmgenInputError(f'{where}: must be an object with exactly the keys "q" and "mu"')
        parsed.append(
            (_vector(state["q"], desc.n, f"{where}.q"), _vector(state["mu"], desc.n, f"{where}.mu"))
        )
    return values, parsed


IDENTIFIED_KEYS = tuple(k for k in EVAL_KEYS if k not in ("Mbar", "Cbar", "gbar"))


def evaluate_request(
    text: str,
    desc: RobotDescription,
    backend_name: str,
    source: str = "input",
    identified: dict | None = None,
) -> dict:
    """With ``identified`` parameters (a parameter file), the request's own params are applied on
    top of them and the joint-space quantities are left out (see ``amgen eval --params``)."""
    data = parse_json(text, source)
    if (
        identified is not None
        and isinstance(data, dict)
        and isinstance(data.get("params", {}), dict)
    ):
        data = dict(data, params={**identified, **(data.get("params") or {})})
    values, states = parse_request(data, desc, source)
    engine = backend(backend_name, desc, values)
    keys = EVAL_KEYS if identified is None else IDENTIFIED_KEYS
    import numpy as np

    with np.errstate(all="ignore"):  # overflow is checked below, per state
        outputs = engine.evaluate_many(states)
    results = []
    for i, out in enumerate(outputs):
        bad = [key for key in keys if not np.all(np.isfinite(out[key]))]
        if bad:
            raise AmgenInputError(
                f"{source}: states[{i}]: {bad[0]} is not finite at this state: the "
                "values are too large for double precision (README: Limits)"
            )
        results.append({key: out[key].tolist() for key in keys})
    return {"params": values, "results": results}
