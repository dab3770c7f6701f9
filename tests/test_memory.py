"""The symbolic work's memory in bytes (``amgen.memory``): this process and its workers counted
once each, and a derivation above its budget refused (exit 2, nothing written) instead of
growing until the kernel kills it. tiago_pro's arm imported without snapping its ``3.14`` rad
passed 12 GB in the Christoffel symbols' workers before the polynomial-term limit saw it."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time

import pytest

from amgen import limits, memory
from amgen.cli import main
from amgen.errors import DerivationTooLarge
from amgen.parallel import forked_map

MIB = 2**20
BLOCK = 200 * MIB  # what a test allocates, well above the sampling's noise (a few MiB)


def _hold(size: int, ready, release) -> None:
    block = b"\1" * size  # written, so resident
    ready.set()
    release.wait(60)
    del block


def _growing(chunks: int) -> int:
    """Allocates 10 MiB every 10 ms and holds it: ``chunks`` x 10 MiB unless stopped first."""
    held = []
    for _ in range(chunks):
        held.append(b"\1" * (10 * MIB))
        time.sleep(0.01)
    return len(held)


def _growing_then_waiting(chunks: int) -> None:
    _growing(chunks)
    time.sleep(60)


@pytest.fixture
def budget_of(monkeypatch):
    """Sets ``$AMGEN_MAX_MEMORY_MB`` to what this process holds now plus ``extra`` bytes."""

    def set_budget(extra: int) -> int:
        limit = (memory.held() + extra) // MIB
        monkeypatch.setenv(limits.MEMORY_VARIABLE, str(limit))
        return limit

    return set_budget


def test_a_forked_worker_counts_its_own_pages_and_its_inherited_ones_once():
    """PSS, not RSS: a forked child maps all of its parent's pages, so the resident sizes would
    count this process twice; the proportional ones count what the child added."""
    context = multiprocessing.get_context("fork")
    ready, release = context.Event(), context.Event()
    before = memory.held()
    child = context.Process(target=_hold, args=(BLOCK, ready, release))
    child.start()
    try:
        assert ready.wait(30)
        added = memory.held() - before
        resident = sum(memory.resident(pid) for pid in memory.tree(os.getpid()))
    finally:
        release.set()
        child.join(30)
    # the block, and at most 40 MiB of the child's own (its interpreter's pages it wrote to)
    assert BLOCK <= added <= BLOCK + 40 * MIB
    assert resident - before >= BLOCK + 0.5 * before  # what RSS would have said


def test_memory_growing_here_is_refused_soon_after_the_budget(budget_of):
    limit = budget_of(100 * MIB)
    with pytest.raises(DerivationTooLarge) as caught, memory.budget():
        _growing(60)  # 600 MiB: would pass the budget by 500 MiB
    held = int(str(caught.value).split("held ")[1].split(" MiB")[0])
    assert f"more than the memory budget of {limit} MiB (${limits.MEMORY_VARIABLE})" in str(
        caught.value
    )
    # one sampling interval (0.25 s) at 1 GiB/s at most: within 300 MiB above the budget
    assert limit < held <= limit + 300
    assert signal.getsignal(signal.SIGALRM) == signal.SIG_DFL
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0) and memory._OWNER == []


def test_memory_growing_in_the_workers_is_refused_and_ends_them(budget_of):
    """The main process waits for its workers (a futex, which the timer's signal interrupts);
    the workers are killed when the error leaves the pool."""
    budget_of(200 * MIB)
    start = time.monotonic()
    with pytest.raises(DerivationTooLarge, match="more than the memory budget"), memory.budget():
        forked_map(_growing_then_waiting, [40, 40], 2)
    assert time.monotonic() - start < 20  # not the workers' 60 s
    deadline = time.monotonic() + 10
    while memory._children(os.getpid()) and time.monotonic() < deadline:
        time.sleep(0.05)  # killed: reaped by the pool's thread
    assert memory._children(os.getpid()) == []


_SLOW_FORKS: list[float] = []  # seconds that this process's forks wait in their callbacks
os.register_at_fork(before=lambda: time.sleep(sum(_SLOW_FORKS)))


def test_a_sample_that_falls_in_a_fork_is_not_lost(monkeypatch):
    """A signal handler's exception raised in a fork's callbacks (``os.register_at_fork``) is
    swallowed: CI's ``amgen generate`` lost its budget's in logging's, and went on without one.
    Two samples fall in this fork's callbacks; the error comes after them, and nothing is lost."""
    monkeypatch.setenv(limits.MEMORY_VARIABLE, "1")  # 1 MiB: every sample is above it
    lost = []
    monkeypatch.setattr("sys.unraisablehook", lost.append)
    _SLOW_FORKS.append(0.6)
    try:
        with pytest.raises(DerivationTooLarge, match="more than the memory budget of 1 MiB"):
            with memory.budget():
                forked_map(_growing_then_waiting, [0, 0], 2)
    finally:
        _SLOW_FORKS.clear()
    assert lost == []


def test_an_error_caught_by_the_work_is_raised_again(monkeypatch):
    """Code that catches every exception (SymPy's fallbacks do) does not end the budget: the
    next samples raise again, and a block that ends all the same raises at its end."""
    monkeypatch.setenv(limits.MEMORY_VARIABLE, "1")
    caught = 0
    with pytest.raises(DerivationTooLarge), memory.budget():
        for _ in range(20):  # 1 s: about 4 samples
            try:
                time.sleep(0.05)
            except Exception:
                caught += 1
    assert caught >= 2


def test_the_handlers_of_an_exit_are_not_interrupted(monkeypatch):
    """While Ctrl-C's exception (or the budget's own) is handled, a pool kills its workers: a
    sample does not raise there."""
    monkeypatch.setenv(limits.MEMORY_VARIABLE, "1")
    cleaned = False
    with pytest.raises(KeyboardInterrupt), memory.budget():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            time.sleep(0.6)  # two samples
            cleaned = True
            raise
    assert cleaned


def test_within_the_budget_the_work_runs_and_returns(budget_of):
    budget_of(400 * MIB)
    with memory.budget():
        assert forked_map(_growing, [10, 10], 2)[0] == [10, 10]


def test_nested_blocks_and_forked_children_add_no_second_budget(budget_of):
    budget_of(400 * MIB)
    with memory.budget():
        handler = signal.getsignal(signal.SIGALRM)
        assert memory._OWNER == [os.getpid()] and not memory._can_watch()
        with memory.budget():
            assert signal.getsignal(signal.SIGALRM) is handler
        assert signal.getitimer(signal.ITIMER_REAL) != (0.0, 0.0)  # the outer one still runs
        # a forked worker inherits the owner, so it does not start one of its own
        assert forked_map(lambda x: memory._can_watch(), [1, 2], 2)[0] == [False, False]
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_sigalrm_taken_by_the_caller_is_left_alone(monkeypatch):
    monkeypatch.setenv(limits.MEMORY_VARIABLE, "1")  # 1 MiB: would refuse at the first sample

    def callers(signum, frame):
        pass

    previous = signal.signal(signal.SIGALRM, callers)
    try:
        with memory.budget():
            assert signal.getsignal(signal.SIGALRM) is callers
            time.sleep(0.6)
    finally:
        signal.signal(signal.SIGALRM, previous)


def test_the_default_budget_is_a_fraction_of_the_memory_available(monkeypatch):
    monkeypatch.delenv(limits.MEMORY_VARIABLE, raising=False)
    limit, source = limits.memory_budget(1000 * MIB)
    assert limit == 800 * MIB  # 80 %, as the README says
    assert source == "80% of the 1000 MiB available when the work started; " + (
        "$AMGEN_MAX_MEMORY_MB sets it"
    )
    assert limits.memory_budget(None)[0] >= 2**62  # unknown: no budget


def test_a_derivation_above_its_budget_is_one_line_and_writes_nothing(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv(limits.MEMORY_VARIABLE, "30")  # less than this process holds already
    out = tmp_path / "generated"
    assert main(["generate", "--robot", "paper", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("amgen: error: ") and "paper.toml: robot 'paper'" in err
    assert "more than the memory budget of 30 MiB ($AMGEN_MAX_MEMORY_MB)" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["", "0", "-5", "1.5", "2_000", "many"])
def test_a_bad_memory_budget_is_an_error_before_any_work(tmp_path, capsys, monkeypatch, value):
    monkeypatch.setenv(limits.MEMORY_VARIABLE, value)
    out = tmp_path / "generated"
    assert main(["generate", "--robot", "paper", "--out", str(out), "--quiet"]) == 2
    problem = "must be a positive integer (a number of MiB)"
    assert capsys.readouterr().err == f"amgen: error: AMGEN_MAX_MEMORY_MB={value!r}: {problem}\n"
    assert not out.exists()
