"""The two forms of Cbar(q, q_dot) q_dot (eq. 31): from the Christoffel symbols of Mbar, and by a
recursive Newton-Euler pass (``derive.newton_euler``); which one a robot gets
(``derive.dynamics.cheaper_nested``).

Tolerance of the comparisons: 1e-12 relative to the largest entry. Both forms are a few hundred
to a few thousand operations on O(1) values in double precision (rounding near 1e-15); a missing
or wrong term changes an entry by the size of a term, 1e-3 or more of the values.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.dynamics import (
    christoffel_symbols,
    coriolis_forces,
    inertia_rows,
    recursive_forces,
)
from amgen.derive.newton_euler import axial_inertia_forces

from amgen.model.description import bundled_robots


@functools.cache
def model(name):
    return derive_model(name)


def points(m, seed: int, count: int = 12):
    """Random states and random parameters."""
    rng = np.random.default_rng(seed)
    syms = m.symbols
    for _ in range(count):
        point = {s: rng.uniform(-2.0, 2.0) for s in list(syms.q) + list(syms.qdot)}
        point.update({p: rng.uniform(0.2, 1.5) for p in syms.parameters})
        yield point


def evaluate(forces: sp.Matrix, point: dict) -> np.ndarray:
    return np.array([float(e.xreplace(point)) for e in forces])


def christoffel_form(m) -> sp.Matrix:
    c = christoffel_symbols(m.dynamics.Mbar, m.symbols)
    return coriolis_forces(c, len(m.symbols.q), m.symbols.qdot)


def recursive_form(m) -> sp.Matrix:
    return recursive_forces(m.description, m.symbols, m.kinematics)


@pytest.mark.parametrize("name", bundled_robots())
def test_the_recursive_form_equals_the_christoffel_form(name):
    """Point masses with offsets, fixed rotations between joints, rigid bodies (hextilt,
    borinot, arm4dof) and axial inertias, on every bundled robot."""
    m = model(name)
    recursive, christoffel = recursive_form(m), christoffel_form(m)
    for point in points(m, seed=3):
        expected = evaluate(christoffel, point)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(evaluate(recursive, point) - expected).max() <= 1e-12 * scale, name


def test_axial_inertia_forces_are_lagrange_s_equation_of_their_energy():
    """arm4dof's last axial inertia turns about an axis whose row ``a_j . a_i`` depends on q,
    so its two correction terms do not vanish. Against Lagrange's equation of
    ``K = sum 1/2 I_i (w_i . q_dot)^2`` differentiated by SymPy, at q_ddot = 0."""
    m = model("arm4dof")
    syms = m.symbols
    q, qdot = syms.q, sp.Matrix(syms.qdot)
    rows = inertia_rows(m.description, syms, m.kinematics)
    assert any(sp.Matrix(row).has(*q) for _, row in rows)
    n = len(q)
    K = sum(
        inertia * (sp.Matrix([0] * (n - len(row)) + list(row)).T * qdot)[0, 0] ** 2 / 2
        for inertia, row in rows
    )
    lagrange = sp.Matrix(
        [
            sum(K.diff(qdot[j]).diff(q[k]) * qdot[k] for k in range(n)) - K.diff(q[j])
            for j in range(n)
        ]
    )
    ours = axial_inertia_forces(rows, syms)
    for point in points(m, seed=4, count=6):
        expected = evaluate(lagrange, point)
        assert np.abs(evaluate(ours, point) - expected).max() <= 1e-12 * np.abs(expected).max()
        assert np.abs(expected).max() > 1e-3  # not vacuous


def test_a_spinning_point_mass_by_hand(spinner):
    """A mass m on an arm of length l turning at rate w about a vertical joint at the platform's
    centre (psi at rest; the link's axial inertia adds nothing): the centripetal force
    ``m l w^2`` pulls the platform towards the mass, ``-m l w^2 (cos(psi + q1), sin(psi + q1))``
    on x and y, and no torque."""
    m = derive_model(spinner)
    syms = m.symbols
    psi, q1 = syms.q[3], syms.q[4]
    mass, length = syms.parameter("m1"), syms.parameter("l")
    w = 1.7
    point = {s: 0.0 for s in syms.qdot} | {syms.qdot[4]: w, psi: 0.4, q1: -1.1}
    point |= {s: 0.2 for s in syms.q[:3]} | {mass: 0.5, length: 0.3}
    pull = 0.5 * 0.3 * w**2
    expected = [-pull * np.cos(0.4 - 1.1), -pull * np.sin(0.4 - 1.1), 0.0, 0.0, 0.0]
    np.testing.assert_allclose(evaluate(recursive_form(m), point), expected, rtol=0, atol=1e-15)


def test_which_form_each_robot_gets():
    """The paper robot keeps the Christoffel form (the recursive one is no smaller there),
    arm4dof gets the recursive one (its generated functions 18-25 % smaller)."""
    paper, arm = model("paper"), model("arm4dof")
    assert paper.dynamics.Cbar_qdot == christoffel_form(paper)
    assert arm.dynamics.Cbar_qdot == recursive_form(arm)
    assert arm.dynamics.Cbar_qdot != christoffel_form(arm)
