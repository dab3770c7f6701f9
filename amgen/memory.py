"""The memory of the symbolic work in bytes: this process and its workers, sampled, within a
budget.

The polynomial-term limit (:func:`amgen.limits.polynomial_terms`) bounds the expansions it
counts; memory can grow elsewhere. tiago_pro's arm imported without snapping its ``3.14`` rad
passed 12 GB in the Christoffel symbols' workers before any count refused it (2026-12-25), on
a machine of 24 GB without swap, where the kernel's OOM killer would have been next.

Within :func:`budget`, a real-time timer (``setitimer``, SIGALRM every :data:`INTERVAL` s) sums
the proportional set size (PSS: a page shared by k processes counts 1/k in each, so the pages
that forked workers inherit count once) of this process and its descendants, and raises
:class:`~amgen.errors.DerivationTooLarge` in this process when the sum is above
:func:`amgen.limits.memory_budget`; a pool open at that moment kills its workers
(:func:`amgen.parallel.process_pool`). The resident sizes are summed first (cheap, and never
less than the PSS); the PSS is read only when they are above the budget.

An exception raised by a signal handler lands wherever the interpreter is. The sample does not
raise while a pool forks (the fork's callbacks would swallow it) or while an exception on its
way out is handled, and raises again at each sample while the block goes on (code that caught
it). A timer rather than a thread: a thread would make every fork of the workers a fork of a
multi-threaded process.

Where there is no ``/proc/self/smaps_rollup`` (not Linux), outside the main thread, when SIGALRM
or the real-time timer is taken already, and in a process that a budgeted process forked (its
parent counts it), the block runs without a budget.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

from amgen import limits, parallel
from amgen.errors import DerivationTooLarge

INTERVAL = 0.25  # seconds between two samples
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096
_OWNER: list[int] = []  # the pid whose budget runs; a forked child inherits it and adds none


def _children(pid: int) -> list[int]:
    """The processes that ``pid``'s threads started (none if it has ended)."""
    found: list[int] = []
    with contextlib.suppress(OSError):
        for task in os.listdir(f"/proc/{pid}/task"):
            with contextlib.suppress(OSError), open(f"/proc/{pid}/task/{task}/children") as f:
                found.extend(int(child) for child in f.read().split())
    return found


def tree(pid: int) -> list[int]:
    """``pid`` and its descendants."""
    found, pending = [], [pid]
    while pending:
        found.append(pending.pop())
        pending.extend(_children(found[-1]))
    return found


def resident(pid: int) -> int:
    """Resident bytes of ``pid`` (0 if it has ended): the second field of ``statm``, in pages."""
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, IndexError, ValueError):
        return 0


def _kib(path: str, field: str) -> int | None:
    """The ``field: N kB`` line of a ``/proc`` file in bytes (None: no file, no such line)."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(field):
                    return int(line.split()[1]) * 1024
    except (OSError, IndexError, ValueError):
        pass
    return None


def proportional(pid: int) -> int:
    """Proportional set size of ``pid`` in bytes (0 if it has ended)."""
    return _kib(f"/proc/{pid}/smaps_rollup", "Pss:") or 0


def held() -> int:
    """Bytes held by this process and its descendants, each shared page counted once (PSS)."""
    return sum(proportional(pid) for pid in tree(os.getpid()))


def _above(limit: int) -> int:
    """:func:`held` if it is above ``limit``, else 0 (without reading the PSS when the resident
    sizes, which are never smaller, are within it)."""
    if sum(resident(pid) for pid in tree(os.getpid())) <= limit:
        return 0
    used = held()
    return used if used > limit else 0


def _can_watch() -> bool:
    return (
        not _OWNER
        and os.path.exists("/proc/self/smaps_rollup")
        and threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGALRM) == signal.SIG_DFL
        and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    )


@contextlib.contextmanager
def budget(work: str = ""):
    """The block's memory, with its workers', held within :func:`amgen.limits.memory_budget`
    (a :class:`~amgen.errors.DerivationTooLarge` whose message starts with ``work``, when above
    it); nested blocks are harmless. A bad ``$AMGEN_MAX_MEMORY_MB`` is an error before the
    block runs."""
    limit, source = limits.memory_budget(_kib("/proc/meminfo", "MemAvailable:"))
    if not _can_watch():
        yield
        return

    over: list[str] = []  # the message of a sample above the budget
    prefix = f"{work}: " if work else ""

    def sample(signum, frame):
        if _OWNER != [os.getpid()] or parallel.forking() or _leaving():
            return  # a forked child, the end, or a moment not to interrupt: the next sample
        used = _above(limit)
        if used:
            over.append(
                f"{prefix}its processes held {used / 2**20:.0f} MiB, more than the memory "
                f"budget of {limit / 2**20:.0f} MiB ({source})"
            )
            raise DerivationTooLarge(over[-1])

    _OWNER.append(os.getpid())
    previous = signal.signal(signal.SIGALRM, sample)
    signal.setitimer(signal.ITIMER_REAL, INTERVAL, INTERVAL)
    try:
        yield
    finally:
        _OWNER.clear()  # first: a signal already on its way finds no budget
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    if over:  # the block went on: code it interrupted caught the exception (``except Exception``)
        raise DerivationTooLarge(over[-1])


def _leaving() -> bool:
    """Whether an exception on its way out is being handled: this budget's, Ctrl-C's or an
    exit's. A sample that raised in its handlers would cut short their cleaning up (a pool's kill
    of its workers); an ordinary exception's handlers can be long computations (SymPy's
    fallbacks), and are sampled."""
    error = sys.exc_info()[1]
    return isinstance(error, DerivationTooLarge) or not isinstance(error, (Exception, type(None)))
