"""Digests of what generated code depends on, known without rendering it (issue 11: import only
what a command needs).

A scenario's reference and closed loop are rendered from SymPy expressions
(:mod:`amgen.control.refcode`, jinja2 templates) and built into the cache; rendering takes about a
second and imports SymPy and jinja2. A robot of the user's own is derived and rendered into the
cache (:mod:`amgen.runtime.loader`; 20-40 s for a 7-joint arm). As acados skips regeneration when
a hash of the problem matches, the cache is also indexed by a digest of the *inputs*: amgen's
version and sources (``amgen/``, ``derive/``), the templates, the C runtime and the committed
generated code, plus what the caller names (the scenario, the robot's description, the
precision). A command whose code was rendered before finds it through this index without
importing SymPy; any change of an input gives another digest, hence a fresh render, as before.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

from amgen import __version__, atomic, resources


@cache
def sources_digest() -> str:
    """amgen's version, and the path, size and modification time of every file of its sources,
    templates, C runtime and generated code (as make decides what to rebuild: stat, no reading;
    an edit, a checkout or a reinstall changes them)."""
    h = hashlib.sha256(__version__.encode())
    package = Path(__file__).resolve().parents[1]
    folders = [package, resources.templates(), resources.c_runtime(), resources.generated()]
    checkout = resources.checkout()
    folders += [checkout / "derive"] if checkout else []
    for folder in folders:
        for path in sorted(p for p in folder.rglob("*") if p.is_file() and _source(p)):
            stat = path.stat()
            h.update(f"{path.relative_to(folder)}\0{stat.st_size}\0{stat.st_mtime_ns}\0".encode())
    return h.hexdigest()


def _source(path: Path) -> bool:
    return "__pycache__" not in path.parts and path.suffix not in (".pyc", ".so")


def digest(*parts: str | bytes) -> str:
    """A digest of :func:`sources_digest` and ``parts`` (e.g. a scenario's repr, a file's text)."""
    h = hashlib.sha256(sources_digest().encode())
    for part in parts:
        h.update(b"\0" + (part if isinstance(part, bytes) else part.encode()))
    return h.hexdigest()[:24]


def _entry(kind: str, key: str) -> Path:
    return resources.cache_dir() / "inputs" / kind / key


def lookup(kind: str, key: str) -> str | None:
    """What :func:`record` stored for ``key`` (a digest) under ``kind``, or None."""
    try:
        return _entry(kind, key).read_text(encoding="utf-8")
    except OSError:
        return None


def record(kind: str, key: str, value: str) -> None:
    path = _entry(kind, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(path, value)
