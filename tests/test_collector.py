"""The garbage collector's thresholds during symbolic work (amgen.collector)."""

from __future__ import annotations

import gc
from types import SimpleNamespace

import pytest
import sympy as sp
from amgen.derive.simplify import ring_polynomial
from sympy.polys.rings import PolyElement

from amgen.collector import THRESHOLDS, symbolic_work


@pytest.fixture
def thresholds():
    previous = gc.get_threshold()
    gc.set_threshold(123, 4, 5)
    yield
    gc.set_threshold(*previous)


def test_the_thresholds_are_raised_in_the_block_and_restored_after(thresholds):
    with symbolic_work():
        assert gc.get_threshold() == THRESHOLDS != (123, 4, 5)
        with symbolic_work():
            pass
        assert gc.get_threshold() == THRESHOLDS
    assert gc.get_threshold() == (123, 4, 5)


def test_the_thresholds_are_restored_after_an_error(thresholds):
    with pytest.raises(KeyboardInterrupt), symbolic_work():
        raise KeyboardInterrupt
    assert gc.get_threshold() == (123, 4, 5)


def test_the_derivation_and_code_generation_run_with_them(thresholds, monkeypatch):
    """derive_model and robot_files (what a worker of ``amgen generate`` runs) see them."""
    import amgen.derive.model as model

    from amgen.codegen import emit

    seen = []
    monkeypatch.setattr(model, "_derived", lambda *a: seen.append(gc.get_threshold()))
    monkeypatch.setattr(emit, "model_ir_and", lambda *a: seen.append(gc.get_threshold()) or 1 / 0)
    model.derive_model("paper")
    with pytest.raises(ZeroDivisionError):
        emit.robot_files(SimpleNamespace(description=SimpleNamespace(path="x.toml", name="x")))
    assert seen == [THRESHOLDS, THRESHOLDS] and gc.get_threshold() == (123, 4, 5)


def test_the_ring_releases_its_polynomials_itself():
    """Its recursive ``convert`` is a reference cycle, which only the collector frees: the memo
    holding every subtree's polynomial is emptied when the expansion ends instead. With the
    collector off, no dictionary is left holding a polynomial of more than one term (the
    generators, held by the ring, have one)."""
    x, y = sp.symbols("x y")
    gc.collect()
    gc.disable()
    try:
        result = ring_polynomial((x + y) ** 3 * (x - y) + (x + y) ** 3, [x, y])
        held = [
            v
            for o in gc.get_objects()
            if type(o) is dict
            for v in list(o.values())
            if isinstance(v, PolyElement) and len(v) > 1 and v is not result
        ]
    finally:
        gc.enable()
    assert len(result) == 8 and held == []
