"""One robot's derivation and code generation in forked processes (``amgen.parallel``): the same
files as the serial run, byte for byte."""

from __future__ import annotations

import gc
import multiprocessing
import os
import time

import numpy as np
import pytest
import sympy as sp
from amgen.derive.simplify import pythagorean_polynomials
from threadpoolctl import threadpool_info, threadpool_limits

from amgen.codegen.emit import _derive_and_render
from amgen.parallel import forked_map, process_pool


def test_forked_map_keeps_the_order_and_runs_meanwhile_here():
    parent = os.getpid()
    state = {}

    def here():
        state["ran"] = os.getpid()
        return "done"

    results, extra = forked_map(lambda x: (x * x, os.getpid()), [3, 1, 2], 2, here)
    assert [r for r, _ in results] == [9, 1, 4]
    assert all(pid != parent for _, pid in results)  # computed by the workers
    assert extra == "done" and state["ran"] == parent  # meanwhile ran here, its effects kept


def test_forked_map_is_serial_with_one_worker():
    results, extra = forked_map(lambda x: os.getpid(), [1, 2], 1)
    assert results == [os.getpid()] * 2 and extra is None


def test_the_workers_inherit_a_frozen_heap_and_the_caller_gets_it_back():
    """The caller's objects are frozen for the workers (their full collections skip them) and
    unfrozen after the map, also when it fails: left frozen, they would never be collected."""
    before = gc.get_freeze_count()
    inherited = [[i] for i in range(1000)]  # tracked by the collector, so frozen with the rest
    results, _ = forked_map(lambda x: (gc.get_freeze_count(), len(inherited)), [1, 2], 2)
    assert all(frozen >= len(inherited) for frozen, _ in results)
    assert gc.get_freeze_count() == before

    def fails(x):
        raise ValueError(x)

    with pytest.raises(ValueError):
        forked_map(fails, [1, 2], 2)
    assert gc.get_freeze_count() == before


def test_expressions_come_back_equal_and_usable():
    """Sums, products and powers are sent rebuilt from their arguments, not re-canonicalized:
    what arrives equals what was sent, and computes on as SymPy's own (here: the same CSE)."""
    x, y, k = sp.symbols("x y k", real=True)

    def build(i: int):
        e = (k * sp.sin(x) + i) ** 2 * y - sp.cos(x + y) / (k + i) + sp.Rational(1, 3) * x
        return [e, sp.expand(e), sp.Matrix([[e, 0], [x * y, -x]])]

    sent = [build(i) for i in range(3)]
    received, _ = forked_map(build, range(3), 2)
    assert received == sent
    assert [hash(e) for r in received for e in r[:2]] == [hash(e) for r in sent for e in r[:2]]
    assert sp.cse([e for r in received for e in r[:2]]) == sp.cse([e for r in sent for e in r[:2]])
    assert sp.expand(received[2][0] - sent[2][0]) == 0


def test_equal_results_of_two_workers_come_back_as_one_object():
    """Each result is a pickle of its own; their equal sums and products are unpickled through
    ``amgen.interning.interned``, so the caller's dictionaries find them by identity (the
    sums are built in the workers, after the fork: no object is inherited). Products of
    non-commuting factors keep SymPy's own pickling."""
    x, y = sp.symbols("x y", real=True)
    a, b = sp.symbols("a b", commutative=False)

    def build(i: int):
        return [sp.Add(x * y, sp.sin(x) * (y + 7), sp.Rational(5, 3)), a * b * a]

    (first, nc_first), (second, nc_second) = forked_map(build, [0, 1], 2)[0]
    assert first is second and first.args[1] is second.args[1]
    assert first == build(0)[0] and nc_first == nc_second == a * b * a


def test_polynomials_converted_in_two_processes_are_the_serial_ones():
    """``pythagorean_polynomials`` in two processes: the same polynomials, in the serial ring,
    their terms in the same order (the regressor's rows are summed in that order)."""
    x, y, v = sp.symbols("x y v", real=True)
    exprs = [
        (sp.sin(x) ** 3 * v + sp.cos(y) / 3) * (sp.sin(y) + v**2) ** 2,
        sp.Rational(2, 7) * sp.sin(x) ** 2 * sp.sin(y) ** 4 - v,
        sp.cos(x) * sp.cos(y) * (v + 1) ** 3,
    ]
    serial, k = pythagorean_polynomials(exprs, (v,), 1)
    forked, k_forked = pythagorean_polynomials(exprs, (v,), 2)
    assert k == k_forked == 2
    assert all(p.ring is serial[0].ring for p in forked)
    assert [list(p.items()) for p in forked] == [list(p.items()) for p in serial]


def test_a_robot_in_two_processes_gives_the_serial_files():
    """borinot: rigid bodies, fixed rotations, the Christoffel form; its Christoffel symbols,
    regressor rows and functions' CSE are then split between processes."""
    assert _derive_and_render("borinot", 2) == _derive_and_render("borinot", 1)


def _interrupt_after_a_second():
    time.sleep(1)  # the workers are in their tasks by now
    raise KeyboardInterrupt  # as Ctrl-C, or SIGTERM's exit (amgen.cli)


def test_an_interruption_ends_forked_workers_at_once():
    """Tasks of ten minutes, interrupted here after a second: the map raises at once and no
    worker is left, where the executor's own exit waited for every task. (60 s only bounds the
    test: the old wait was 600 s and more.)"""
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        forked_map(lambda x: time.sleep(600), [1, 2, 3], 2, _interrupt_after_a_second)
    assert time.monotonic() - started < 60
    assert multiprocessing.active_children() == []


def test_a_pool_left_by_an_exception_kills_its_workers():
    """As ``amgen generate`` of several robots uses it (``pool.map``, results as they come)."""
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt), process_pool(2) as pool:
        results = pool.map(time.sleep, [600, 600, 600])
        _interrupt_after_a_second()
        list(results)
    assert time.monotonic() - started < 60
    assert multiprocessing.active_children() == []


def test_a_pool_left_normally_waits_for_its_results():
    with process_pool(2) as pool:
        assert list(pool.map(abs, [-1, -2, 3])) == [1, 2, 3]
    assert multiprocessing.active_children() == []


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_blas_runs_one_thread_a_process_while_a_pool_is_open():
    """The workers fill the cores: OpenBLAS's own threads would spin on them (so101's SVD 0.83
    s against 0.12 s, ``amgen.parallel``). Limited here and in the workers, lifted after."""
    np.linalg.svd(np.eye(3))  # BLAS loaded
    libraries = len(_blas_threads())
    assert libraries, "numpy's BLAS is not seen by threadpoolctl"
    one, two = [1] * libraries, [2] * libraries
    with threadpool_limits(limits=2, user_api="blas"):  # a default above one on any host
        workers, here = forked_map(lambda x: _blas_threads(), [1, 2], 2, _blas_threads)
        assert workers == [one, one] and here == one
        with process_pool(2) as pool:
            assert pool.submit(_blas_threads).result() == one
        assert _blas_threads() == two
