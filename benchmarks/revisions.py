"""The repository at another git revision, for the benchmarks that time this tree against an
earlier one in the same run: a file of it (``fd_revisions.py``, ``python_speed.py``,
``montecarlo_per_run.py``), or a whole tree to import amgen from (``generate_speed.py``,
``identify_speed.py``)."""

from __future__ import annotations

import subprocess
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def file_at(revision: str, path: str) -> str:
    """The text of ``path`` (relative to the repository root) at ``revision``."""
    return subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{revision}:{path}"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout


def tree_at(revision: str, where: Path) -> Path:
    """``git archive revision`` extracted into ``where`` (created)."""
    where.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", revision], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where


def overlay(tree: Path, where: Path) -> Path:
    """A directory to put on ``PYTHONPATH`` that imports amgen from ``tree`` only: ``amgen/``
    whose entries link to the tree's, plus the folders ``pyproject.toml`` maps into the package
    (``amgen/derive`` -> ``derive/``, ...). ``PYTHONPATH=tree`` alone would import
    ``amgen.derive``, ``amgen.generated``, ``amgen.robots``, ... from the editable install, i.e.
    from this checkout."""
    package = where / "amgen"
    package.mkdir(parents=True)
    for entry in (tree / "amgen").iterdir():
        (package / entry.name).symlink_to(entry)
    mapping = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"]
    for name, folder in mapping["package-dir"].items():
        if name != "amgen":
            (package / name.removeprefix("amgen.")).symlink_to(tree / folder)
    return where
