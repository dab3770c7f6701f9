"""Atomic file writes: a temporary file in the same directory, flushed and fsynced, then renamed.

An interrupted command (Ctrl-C, SIGTERM, a full disk) leaves either the old file or the new one,
never a torn one. Every output file amgen writes goes through :func:`write_text`,
:func:`write_bytes`, :func:`open_atomic` or :func:`save_figure`. Numbers meant for output are
checked by :func:`finite_json` (no NaN/Infinity ever reaches a file).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
from pathlib import Path

from amgen.errors import AmgenInputError


@contextlib.contextmanager
def open_atomic(path, mode: str = "w", **kwargs):
    """``with open_atomic(path) as f: ...``: f is a temporary file beside ``path``; on a normal
    exit it replaces ``path``, on an exception (KeyboardInterrupt included) it is removed.

    The temporary file's name is chosen before the file exists, and the file is created inside the
    ``try``, so an interruption at any moment leaves no temporary file behind: with
    ``tempfile.mkstemp`` a SIGTERM between its creation of the file and its return left one
    whose name nobody knew (``tests/test_interrupt.py`` interrupts at every line). ``O_EXCL``
    with the mode ``0o666`` gives what ``open()`` gives, the umask applied by the kernel; 128
    random bits make the name another writer's never in practice (mkstemp's has 41, and retries).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(16)}.tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def locked(directory):
    """An exclusive lock on an output directory (``DIR/.lock``, flock): files written together
    under it (a run's log.csv and summary.json) come from the same command when two commands
    write to the same directory at once."""
    import fcntl

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield directory
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def write_text(path, text: str, encoding: str = "utf-8") -> None:
    with open_atomic(path, "w", encoding=encoding, newline="") as f:
        f.write(text)


def write_bytes(path, data: bytes) -> None:
    with open_atomic(path, "wb") as f:
        f.write(data)


def save_figure(fig, path, **kwargs) -> None:
    """``fig.savefig`` through a temporary file (the format from ``path``'s suffix)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or "png")
    with open_atomic(path, "wb") as f:
        fig.savefig(f, **kwargs)


class NonFiniteOutput(AmgenInputError):
    """A NaN or infinity on its way into an output file: nothing is written (exit 2)."""


def _check_finite(value, where="$"):
    if isinstance(value, float) and not math.isfinite(value):
        raise NonFiniteOutput(
            f"{where}: {value} is not finite: refusing to write it (nothing written)"
        )
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_finite(v, f"{where}[{i}]")


def finite_json(value, **kwargs) -> str:
    """``json.dumps`` that refuses NaN and Infinity (``allow_nan=False``), naming the key."""
    _check_finite(value)
    return json.dumps(value, allow_nan=False, **kwargs)


def write_json(path, value, indent: int = 2) -> None:
    write_text(path, finite_json(value, indent=indent) + "\n")
