"""The two forms of Cbar(q, q_dot) q_dot (eq. 31): from the Christoffel symbols of Mbar, and by a
recursive Newton-Euler pass (``derive.newton_euler``); the two forms of the matrix Cbar: the
Christoffel one and half the velocity Jacobian of the recursive forces; which one a robot gets
(``derive.dynamics.cheaper_nested``).

Tolerance of the comparisons: 1e-12 relative to the largest entry. Both forms are a few hundred
to a few thousand operations on O(1) values in double precision (rounding near 1e-15); a missing
or wrong term changes an entry by the size of a term, 1e-3 or more of the values.
"""

from __future__ import annotations

import functools
import re
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.dynamics import (
    christoffel_symbols,
    coriolis_forces,
    coriolis_matrix,
    coriolis_matrix_of_forces,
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


def christoffel_matrix(m) -> sp.Matrix:
    c = christoffel_symbols(m.dynamics.Mbar, m.symbols)
    return coriolis_matrix(c, len(m.symbols.q), m.symbols.qdot)


@pytest.mark.parametrize("name", ["paper", "hextilt"])
def test_half_the_velocity_jacobian_of_the_forces_is_the_christoffel_matrix(name):
    """Cbar_kj = sum_i c_kij q_dot_i = 1/2 d(Cbar q_dot)_k / d q_dot_j, from the recursive forces
    (hextilt: rigid bodies and fixed rotations between joints)."""
    m = model(name)
    nested = coriolis_matrix_of_forces(recursive_form(m), m.symbols.qdot)
    expanded = christoffel_matrix(m)
    for point in points(m, seed=5, count=6):
        expected = evaluate(expanded, point)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(evaluate(nested, point) - expected).max() <= 1e-12 * scale, name
        assert np.abs(expected).max() > 1e-3  # not vacuous


def test_a_long_chain_gets_the_nested_coriolis_matrix(tmp_path):
    """A 4-joint chain whose every joint moves the masses below it (axes y, x, y, x): the nested
    matrix is below the margin (0.54 of the Christoffel one's cost) and is the code's Cbar (the
    regressor starts from the expanded Mbar whatever the form). The bundled robots keep the
    Christoffel matrix (1.4-2.0 times cheaper there)."""
    from conftest import benchmark_script

    path = tmp_path / "chain4.toml"
    path.write_text(benchmark_script("scaling").chain_description(4, "yx"), encoding="utf-8")
    m = derive_model(str(path))
    assert m.dynamics.Cbar != m.dynamics.Cbar_expanded
    for point in points(m, seed=6, count=4):
        expected = evaluate(m.dynamics.Cbar_expanded, point)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(evaluate(m.dynamics.Cbar, point) - expected).max() <= 1e-12 * scale
        point |= {s: 0.7 for s in m.symbols.mu}
        point |= {s: 1.3 for gains in m.symbols.gains.values() for s in gains}
        ref_expected = evaluate(m.reference.C_expanded, point)
        scale = max(1.0, float(np.abs(ref_expected).max()))
        assert np.abs(evaluate(m.reference.C, point) - ref_expected).max() <= 1e-12 * scale
    for name in ("paper", "arm4dof", "hextilt"):
        assert model(name).dynamics.Cbar is model(name).dynamics.Cbar_expanded, name
    # its generated code (C, C++, Python) against SymPy and the independent CasADi derivation,
    # the skew symmetry of Mbar_dot - 2 Cbar and the energy balance
    done = subprocess.run(
        [sys.executable, "-m", "amgen.cli", "verify", "--robot", str(path), "--states", "30"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr[-2000:]
    assert re.search(r"Mbar_dot - 2 Cbar skew .* ok", done.stdout), done.stdout


def test_symbols_left_unsimplified_where_the_nested_forms_win_change_no_form(tmp_path, monkeypatch):
    """A 6-joint chain whose every joint moves mass (axes y, x): its recursive Cbar q_dot and Cbar
    cost less than ``NESTED_MARGIN * CHRISTOFFEL_OVER_MBAR`` times Mbar, so the Christoffel
    symbols are not simplified (icub's arm: 67.9 -> 14.9 s of CPU in them). The forms taken are
    those taken with every symbol simplified, and the unsimplified Christoffel matrix (the
    reference model's ``C_expanded``, for tests) has the same zeros and values."""
    from amgen.derive import dynamics
    from amgen.derive.kinematics import kinematics
    from amgen.derive.symbols import model_symbols
    from conftest import benchmark_script

    from amgen.model.description import load_description

    path = tmp_path / "chain6.toml"
    path.write_text(benchmark_script("scaling").chain_description(6, "yx"), encoding="utf-8")
    desc = load_description(path)
    syms = model_symbols(desc)
    kin = kinematics(desc, syms)
    decided = []
    rule = dynamics.christoffel_form_loses
    monkeypatch.setattr(
        dynamics, "christoffel_form_loses", lambda *a: decided.append(rule(*a)) or decided[-1]
    )
    fast = dynamics.joint_space_dynamics(desc, syms, kin)
    monkeypatch.setattr(dynamics, "christoffel_form_loses", lambda *a: False)
    full = dynamics.joint_space_dynamics(desc, syms, kin)
    assert decided == [True]
    assert fast.Cbar == full.Cbar and fast.Cbar_qdot == full.Cbar_qdot  # the same trees
    assert full.Cbar is not full.Cbar_expanded  # the nested forms, taken on their costs
    assert full.Cbar_qdot == dynamics.recursive_forces(desc, syms, kin)
    zeros = [[e == 0 for e in m.Cbar_expanded] for m in (fast, full)]
    assert zeros[0] == zeros[1] and any(zeros[0]) and not all(zeros[0])
    rng = np.random.default_rng(7)
    for _ in range(3):
        point = {s: rng.uniform(-2.0, 2.0) for s in list(syms.q) + list(syms.qdot)}
        point |= {p: rng.uniform(0.2, 1.5) for p in syms.parameters}
        expected = evaluate(full.Cbar_expanded, point)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(evaluate(fast.Cbar_expanded, point) - expected).max() <= 1e-12 * scale
