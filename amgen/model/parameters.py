"""Parameter values: defaults from the description, user overrides, and their validation.

The same rules are emitted into the generated ``prepare`` functions (C and Python), so a value
rejected here is rejected on the robot too.
"""

from __future__ import annotations

import math

from amgen.errors import AmgenInputError
from amgen.model.description import GAIN_NAMES, RobotDescription

POSITIVE, NONNEGATIVE, FINITE = "> 0", ">= 0", "finite"


def parameter_rules(desc: RobotDescription) -> dict[str, str]:
    """The constraint on each parameter: masses and Gp > 0, inertias, gravity, Gb, Gd >= 0."""
    rules = {p.name: FINITE for p in desc.parameters}
    for name in desc.mass_parameters():
        rules[name] = POSITIVE
    axial = [desc.base_yaw_inertia] + [j.inertia for j in desc.joints]
    # a body's principal moments: a diagonal entry that is one parameter (products of inertia and
    # entries written as products stay finite only: their sign is free)
    diagonal = [
        t.factors[0]
        for _, b in desc.bodies()
        for t in b.inertia[:3]
        if len(t.factors) == 1 and t.coefficient > 0
    ]
    products = desc.product_of_inertia_parameters()
    bounded = [n for n in axial + diagonal if n is not None and n not in products]
    for name in [desc.gravity] + bounded:
        rules[name] = NONNEGATIVE
    rules.update({"Gp": POSITIVE, "Gb": NONNEGATIVE, "Gd": NONNEGATIVE})
    return rules


def _satisfies(value: float, rule: str) -> bool:
    if not math.isfinite(value):
        return False
    return value > 0 if rule == POSITIVE else value >= 0 if rule == NONNEGATIVE else True


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise AmgenInputError(f"{where}: must be a number, got {value!r}")
    return float(value)


def resolve_parameters(desc: RobotDescription, given: dict | None, source: str = "params") -> dict:
    """Defaults overridden by ``given``; every value checked. Raises :class:`AmgenInputError`."""
    given = {} if given is None else given
    if not isinstance(given, dict):
        raise AmgenInputError(f"{source}: must be an object of parameter values")
    known = {p.name for p in desc.parameters}
    unknown = sorted(set(given) - known)
    if unknown:
        raise AmgenInputError(
            f"{source}.{unknown[0]}: unknown parameter for robot {desc.name!r} "
            f"(known: {', '.join(p.name for p in desc.parameters)})"
        )
    rules = parameter_rules(desc)
    values = desc.defaults()
    for name, value in given.items():
        where = f"{source}.{name}"
        if name in GAIN_NAMES:
            if not isinstance(value, list) or len(value) != desc.n:
                raise AmgenInputError(f"{where}: must be a list of {desc.n} numbers")
            values[name] = [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]
        else:
            values[name] = _number(value, where)
    for name, value in values.items():
        for i, v in enumerate(value if isinstance(value, list) else [value]):
            if not _satisfies(v, rules[name]):
                label = f"{source}.{name}" + (f"[{i}]" if isinstance(value, list) else "")
                raise AmgenInputError(
                    f"{label}: must be finite and {rules[name]}, got {v!r}"
                    if rules[name] != FINITE
                    else f"{label}: must be finite, got {v!r}"
                )
    return values


def parameter_vector(desc: RobotDescription, values: dict) -> list[float]:
    """Values in symbol order: scalars as declared, then Gp, Gb, Gd entry by entry."""
    scalars = [values[p.name] for p in desc.parameters if not p.is_vector]
    return scalars + [v for g in GAIN_NAMES for v in values[g]]
