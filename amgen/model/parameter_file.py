"""Parameter files: a TOML file whose ``[parameters]`` table (or the whole file, if it has none)
gives parameter values by name, as ``amgen identify`` writes them; ``simulate --params`` and
``eval --params`` read them."""

from __future__ import annotations

import math
from pathlib import Path

from amgen.errors import AmgenInputError
from amgen.model.description import RobotDescription
from amgen.model.parameters import resolve_parameters


def read_parameter_file(path: str | Path) -> dict:
    from amgen.limits import read_toml

    return read_toml(Path(path))


def load_parameter_file(path: str | Path, desc: RobotDescription) -> dict:
    """The [parameters] table of a parameter file (or a plain table of parameter values)."""
    data = read_parameter_file(path)
    table = data.get("parameters", data)
    if not isinstance(table, dict):
        raise AmgenInputError(f"{path}: parameters: must be a table of parameter values")
    ident = data.get("identification")
    if ident is not None and not isinstance(ident, dict):
        raise AmgenInputError(f"{path}: identification: must be a table")
    if ident is not None and ident.get("robot") not in (desc.name, None):
        raise AmgenInputError(
            f"{path}: identification.robot: identified for {ident['robot']!r}, not {desc.name!r}"
        )
    table = {k: v for k, v in table.items() if not isinstance(v, dict)}
    return resolve_parameters(desc, table, f"{path}: parameters")


def load_delay(path: str | Path, desc: RobotDescription) -> list[float]:
    """The per-channel input delay (s) of a parameter file's ``[model] delay`` (written by
    ``amgen identify``); zeros when the file has none."""
    data = read_parameter_file(path)
    table = data.get("model", {})
    if not isinstance(table, dict) or "delay" not in table:
        return [0.0] * desc.n
    value = table["delay"]
    if (
        not isinstance(value, list)
        or len(value) != desc.n
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise AmgenInputError(f"{path}: model.delay: must be a list of {desc.n} numbers (seconds)")
    if not all(math.isfinite(v) and 0 <= v <= 10 for v in value):
        raise AmgenInputError(f"{path}: model.delay: must be finite, in [0, 10] s, got {value!r}")
    return [float(v) for v in value]
