"""Parameter files: a TOML file whose ``[parameters]`` table (or the whole file, if it has none)
gives parameter values by name, as ``amgen identify`` writes them; ``simulate --params`` and
``eval --params`` read them."""

from __future__ import annotations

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
        raise AmgenInputError(f"{path}: identification.robot: identified for {ident['robot']!r}, "
                              f"not {desc.name!r}")
    table = {k: v for k, v in table.items() if not isinstance(v, dict)}
    return resolve_parameters(desc, table, f"{path}: parameters")

