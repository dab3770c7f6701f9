"""Where amgen's bundled files are, and where it writes what it builds.

The repository's top-level folders ``templates/``, ``robots/``, ``scenarios/``, ``c_runtime/`` and
``generated/`` are mapped into the package at build time (``pyproject.toml``: ``amgen.templates``
is ``templates/``, and so on), so an installed wheel and a checkout (an editable install) find
them the same way: as the folders of those subpackages.

Compiled generated code is cached under :func:`cache_dir`: ``$AMGEN_CACHE_DIR`` if set, else
``build/amgen`` in a checkout, else the user's cache directory (``platformdirs``, e.g.
``~/.cache/amgen`` on Linux). Outputs of the commands default to the current directory.
"""

from __future__ import annotations

import importlib.util
import os
from functools import cache
from pathlib import Path

CACHE_VARIABLE = "AMGEN_CACHE_DIR"


def _folder(package: str) -> Path:
    spec = importlib.util.find_spec(f"amgen.{package}")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(f"amgen is installed without its {package}/ folder (a broken wheel?)")
    return Path(next(iter(spec.submodule_search_locations))).resolve()


@cache
def templates() -> Path:
    return _folder("templates")


@cache
def robots() -> Path:
    return _folder("robots")


@cache
def scenarios() -> Path:
    return _folder("scenarios")


@cache
def c_runtime() -> Path:
    return _folder("c_runtime")


@cache
def generated() -> Path:
    """The committed generated code of the bundled robots."""
    return _folder("generated")


@cache
def checkout() -> Path | None:
    """The repository root when amgen runs from a checkout (editable install), else None."""
    root = templates().parent
    return root if (root / "pyproject.toml").is_file() and (root / "derive").is_dir() else None


def cache_dir() -> Path:
    """Where compiled generated code and derived trees of unbundled robots are cached."""
    if os.environ.get(CACHE_VARIABLE):
        return Path(os.environ[CACHE_VARIABLE]).expanduser().resolve()
    root = checkout()
    if root is not None:
        return root / "build" / "amgen"
    import platformdirs

    return Path(platformdirs.user_cache_dir("amgen"))
