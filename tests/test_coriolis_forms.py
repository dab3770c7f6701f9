"""The two forms of Cbar(q, q_dot) q_dot (eq. 31): from the Christoffel symbols of Mbar, and
nested, from the energy's terms (``derive.dynamics.velocity_product_forces``); which one a robot
gets (``cheapest_forces``); and a long arm, which gets the nested one, through every check.

Tolerance of the symbolic comparisons: 1e-12 relative to the largest entry. Both forms are a few
hundred to a few thousand operations on O(1) values in double precision (rounding near 1e-15);
a missing or wrong term changes an entry by the size of a term, 1e-3 or more of the values.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.dynamics import (
    EnergyTerm,
    christoffel_symbols,
    coriolis_forces,
    energy_terms,
    velocity_product_forces,
)

from amgen.checks import verify
from amgen.model.description import bundled_robots, load_description

SCALING = Path(__file__).resolve().parents[1] / "benchmarks" / "scaling.py"


@functools.cache
def model(name):
    return derive_model(name)


def values(m, seed: int, count: int = 12):
    """Random states and random parameters (gains excluded: Cbar does not contain them)."""
    rng = np.random.default_rng(seed)
    syms = m.symbols
    for _ in range(count):
        point = {s: rng.uniform(-2.0, 2.0) for s in list(syms.q) + list(syms.qdot)}
        point.update({p: rng.uniform(0.2, 1.5) for p in syms.parameters})
        yield point


def evaluate(forces: sp.Matrix, point: dict) -> np.ndarray:
    return np.array([float(e.xreplace(point)) for e in forces])


def nested_forces(m, terms=None) -> sp.Matrix:
    terms = energy_terms(m.description, m.symbols, m.kinematics) if terms is None else terms
    return velocity_product_forces(terms, m.symbols)


def christoffel_forces(m) -> sp.Matrix:
    c = christoffel_symbols(m.dynamics.Mbar, m.symbols)
    return coriolis_forces(c, len(m.symbols.q), m.symbols.qdot)


@pytest.mark.parametrize("name", bundled_robots())
def test_the_nested_form_equals_the_christoffel_form(name):
    m = model(name)
    nested = nested_forces(m)
    for point in values(m, seed=3):
        expected = evaluate(m.dynamics.Cbar_qdot, point)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(evaluate(nested, point) - expected).max() <= 1e-12 * scale, name


@pytest.mark.parametrize("name, rows", [("arm4dof", 1), ("hextilt", 3)])
def test_the_rotations_need_their_own_correction_terms(name, rows):
    """For a point mass the two extra terms of Lagrange's equation cancel; for a link's axial
    inertia whose row changes with q (arm4dof's last joint: ``rows`` 1) and for a rigid body's
    tensor (hextilt: 3) they do not. Treating only those terms as a point mass's gives wrong
    forces, so the comparison above can fail."""
    m = model(name)
    terms = energy_terms(m.description, m.symbols, m.kinematics)
    flipped = [
        dataclasses.replace(t, integrable=True) if t.rates.shape[0] == rows else t for t in terms
    ]
    assert any(not t.integrable and t.rates.free_symbols for t in terms)
    point = next(values(m, seed=4))
    wrong = evaluate(nested_forces(m, flipped), point)
    right = evaluate(m.dynamics.Cbar_qdot, point)
    assert np.abs(wrong - right).max() > 1e-3 * np.abs(right).max()


def test_a_point_mass_by_hand():
    """A point mass m on a massless rod of some length, turning about z at rate w in the plane:
    the centripetal force m length w^2 pulls the mass inwards, so the forces on x and y are
    ``-m length w^2 (cos a, sin a)`` at the angle a."""
    a, w, m, length = sp.symbols("a w m length", real=True)

    class Symbols:  # the two attributes velocity_product_forces reads
        q = (sp.Symbol("x"), sp.Symbol("y"), a)
        qdot = (sp.Symbol("xd"), sp.Symbol("yd"), w)

    x, y = Symbols.q[:2]
    position = sp.Matrix([x + length * sp.cos(a), y + length * sp.sin(a), 0])
    term = EnergyTerm(position.jacobian(Symbols.q), m * sp.eye(3), True)
    at_rest = {Symbols.qdot[0]: 0, Symbols.qdot[1]: 0}
    forces = velocity_product_forces([term], Symbols).xreplace(at_rest).applyfunc(sp.simplify)
    assert forces == sp.Matrix([-m * length * w**2 * sp.cos(a), -m * length * w**2 * sp.sin(a), 0])


def chain_description(joints: int) -> str:
    spec = importlib.util.spec_from_file_location("scaling", SCALING)
    scaling = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scaling)
    return scaling.chain_description(joints)


def test_the_paper_robot_keeps_the_christoffel_form():
    m = model("paper")
    assert m.dynamics.Cbar_qdot == christoffel_forces(m)


def test_a_long_arm_takes_the_nested_form_and_passes_every_check(tmp_path):
    """A 5-joint chain (benchmarks/scaling.py's) gets the nested form, whose generated code is
    smaller there (benchmarks/scaling.py), and its generated model passes every check of
    ``amgen verify``: the C, C++ and Python backends against the SymPy expressions, against the
    independent CasADi derivation from the energies, and the physics identities."""
    path = tmp_path / "chain5.toml"
    path.write_text(chain_description(5))
    desc = load_description(str(path))
    m = derive_model(desc)
    assert m.dynamics.Cbar_qdot == nested_forces(m)
    assert m.dynamics.Cbar_qdot != christoffel_forces(m)
    failed = [r for r in verify.run(desc, count=200, seed=5) if not r.passed]
    assert not failed, [(r.name, r.value, r.limit, r.detail) for r in failed]
