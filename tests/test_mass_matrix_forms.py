"""The two forms of Mbar(q) (eq. 24): expanded (``derive.dynamics.mass_matrix``) and by the
composite-rigid-body algorithm (``derive.composite``); which one a robot's code gets
(``derive.dynamics.cheaper_nested``).

Tolerance of the comparisons: 1e-12 relative to the largest entry. Both forms are at most a few
hundred operations on O(1) values in double precision (rounding near 1e-15); a missing or wrong
term changes an entry by the size of a term, 1e-2 or more of the values here.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.composite import composite_mass_matrix
from amgen.derive.dynamics import cheaper_nested, inertia_rows, mass_matrix, structural_zeros
from amgen.derive.kinematics import kinematics
from amgen.derive.symbols import model_symbols
from conftest import benchmark_script

from amgen.model.description import bundled_robots, load_description


@functools.cache
def forms(path_or_name: str):
    """``(syms, expanded, composite)`` of a robot."""
    desc = load_description(path_or_name)
    syms = model_symbols(desc)
    kin = kinematics(desc, syms)
    composite = composite_mass_matrix(syms, kin, inertia_rows(desc, syms, kin))
    return syms, mass_matrix(desc, syms, kin), composite


def values(M: sp.Matrix, point: dict) -> np.ndarray:
    return np.array([[float(e.xreplace(point)) for e in M.row(i)] for i in range(M.rows)])


def points(syms, seed: int, count: int = 8):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        point = {s: rng.uniform(-2.0, 2.0) for s in syms.q}
        yield point | {p: rng.uniform(0.2, 1.5) for p in syms.parameters}


@pytest.mark.parametrize("name", bundled_robots())
def test_the_composite_form_equals_the_expanded_form(name):
    """Point masses with offsets, fixed rotations between joints (the URDF robots), rigid bodies
    (hextilt, borinot, arm4dof) and axial inertias, on every bundled robot."""
    syms, expanded, composite = forms(name)
    assert composite == composite.T
    for point in points(syms, seed=5):
        expected = values(expanded, point)
        assert np.abs(values(composite, point) - expected).max() <= 1e-12 * np.abs(expected).max()


def test_a_spinning_point_mass_by_hand(spinner):
    """A mass m on an arm of length l about a vertical joint at the platform's centre, the
    platform's yaw inertia I_u and the link's axial inertia I1: the rotation block is ``[[I_u +
    m l^2 + I1, m l^2 + I1], [m l^2 + I1, m l^2 + I1]]``, and a unit rate of either rotation
    moves the mass by ``l (-sin(psi + q1), cos(psi + q1), 0)``."""
    syms, _, composite = forms(str(spinner.path))
    psi, q1 = syms.q[3], syms.q[4]
    m, length, I_u, I1, m_u = (syms.parameter(p) for p in ("m1", "l", "I_u", "I1", "m_u"))
    arm = m * length**2 + I1
    swing = [-m * length * sp.sin(psi + q1), m * length * sp.cos(psi + q1), 0]
    expected = sp.Matrix(
        [
            [m_u + m, 0, 0, swing[0], swing[0]],
            [0, m_u + m, 0, swing[1], swing[1]],
            [0, 0, m_u + m, 0, 0],
            [swing[0], swing[1], 0, I_u + arm, arm],
            [swing[0], swing[1], 0, arm, arm],
        ]
    )
    for point in points(syms, seed=6, count=4):
        np.testing.assert_allclose(
            values(composite, point), values(expected, point), rtol=1e-14, atol=1e-15
        )


def test_structural_zeros_come_from_the_expanded_form():
    x, y = sp.symbols("x y", real=True)
    nested = sp.Matrix([[x * (y + 1) - x * y - x, x], [x, y]])  # the first entry is zero
    expanded = sp.Matrix([[0, x], [x, y]])
    assert structural_zeros(nested, expanded) == sp.Matrix([[0, x], [x, y]])


def test_the_cheaper_form_by_hand():
    x, y, z = sp.symbols("x y z", real=True)
    state = frozenset({x, y, z})
    expanded = sp.Matrix([x * y * z + x * y + x * z])  # 2 + 1 + 1 products, 2 sums: 6
    cheap = sp.Matrix([x * (y * z + y + z)])  # 4 < 0.7 * 6
    dear = sp.Matrix([x * (y * z + y) + x * z])  # 5 >= 0.7 * 6
    assert cheaper_nested(expanded, cheap, state) is cheap
    assert cheaper_nested(expanded, dear, state) is expanded


def test_which_form_each_robot_gets(tmp_path):
    """Every bundled robot keeps the expanded form (the composite one is no smaller there); a
    7-joint chain arm (benchmarks/scaling.py's) gets the composite one: its expanded entries
    depend on all seven angles at once."""
    for name in ("paper", "arm4dof"):
        assert derive_model(name).dynamics.Mbar == forms(name)[1]
    path = tmp_path / "chain7.toml"
    path.write_text(benchmark_script("scaling").chain_description(7), encoding="utf-8")
    syms, expanded, composite = forms(str(path))
    state = frozenset(syms.state())
    chosen = cheaper_nested(expanded, structural_zeros(composite, expanded), state)
    assert chosen != expanded
