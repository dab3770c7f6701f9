"""Rotation chains (derive/rotations.py): a factor is skipped only where it leaves the vector as it
is, so rotating through a chain equals the product of the factors' matrices."""

from __future__ import annotations

import sympy as sp
from amgen.derive import rotations as rot
from hypothesis import given, settings
from hypothesis import strategies as st

a, b, c, q1, q2 = sp.symbols("a b c q1 q2", real=True)
X, Y, Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)


def test_zero_vectors_are_the_number_zero_in_every_entry():
    assert rot.is_zero(sp.zeros(3, 1)) and rot.is_zero(sp.Matrix([sp.Float(0.0), 0, -0.0]))
    assert not rot.is_zero(sp.Matrix([0, a, 0]))


def test_a_factor_leaves_a_vector_on_its_axis_unchanged():
    assert rot.leaves_unchanged(rot.Factor(Z, q1), sp.Matrix([0, 0, a]))
    assert not rot.leaves_unchanged(rot.Factor(Z, q1), sp.Matrix([a, 0, 0]))
    diagonal = rot.unit_axis((1, 1, 0))
    assert rot.leaves_unchanged(rot.Factor(diagonal, q1), sp.Matrix([b, b, 0]))
    # on the axis only once expanded: b (a + c) - a b - b c is zero
    assert rot.leaves_unchanged(rot.Factor(Z, q1), sp.Matrix([b * (a + c) - a * b - b * c, 0, 1]))


_factors = st.builds(
    rot.Factor, st.sampled_from([X, Y, Z, rot.unit_axis((1, 1, 0))]), st.sampled_from([q1, q2])
)
_vectors = st.lists(st.sampled_from([0, 0, a, b, 2, a + b]), min_size=3, max_size=3)


@settings(max_examples=150, deadline=None)
@given(st.lists(_factors, max_size=4).map(tuple), _vectors)
def test_rotating_through_a_chain_is_the_product_of_its_matrices(chain, entries):
    v = sp.Matrix(entries)
    full = sp.eye(3)
    for f in chain:
        full = full * rot.factor_matrix(f)
    assert (rot.rotate(chain, v) - full * v).applyfunc(sp.expand) == sp.zeros(3, 1)
