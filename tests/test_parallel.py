"""One robot's derivation and code generation in forked processes (``amgen.parallel``): the same
files as the serial run, byte for byte."""

from __future__ import annotations

import os

import sympy as sp

from amgen.codegen.emit import _derive_and_render
from amgen.parallel import forked_map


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


def test_a_robot_in_two_processes_gives_the_serial_files():
    """borinot: rigid bodies, fixed rotations, the Christoffel form; its Christoffel symbols,
    regressor rows and functions' CSE are then split between processes."""
    assert _derive_and_render("borinot", 2) == _derive_and_render("borinot", 1)
