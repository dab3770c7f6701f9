"""Derivatives in the polynomial ring (``derive/simplify.py``: ``ring_partials``,
``ring_derivative``, ``added_derivative``, ``at_zero_angle``) and the two derivations built on
them: the rows of eq. 49 formed from the mass matrix's momenta (``derive/regressor.py``) and the
Christoffel symbols' collected forms (``derive/dynamics.py``), each against the expression-tree
route it replaced."""

import pytest
import sympy as sp
from amgen.derive import dynamics
from amgen.derive.kinematics import kinematics
from amgen.derive.model import derive_model
from amgen.derive.regressor import _canonical_polynomials, _rows_of_49, _shifts
from amgen.derive.simplify import (
    added_derivative,
    at_zero_angle,
    cheapest,
    over_the_integers,
    rate_at_zero_angle,
    reduce_sines,
    ring_derivative,
    ring_partials,
    ring_polynomial,
    substitute,
    trigonometric_atoms,
)
from amgen.derive.symbols import model_symbols
from conftest import reduce_pythagorean

from amgen.model.description import load_description

x, y, a = sp.symbols("x y a", real=True)
GENS = [sp.cos(x), sp.cos(x + y), sp.sin(x), sp.sin(x + y), a, x, y]


def test_derivative_is_sympys_by_hand():
    """Sines and cosines of one and two angles, the angle itself, a parameter, powers."""
    expr = a * sp.sin(x) ** 3 * sp.cos(x + y) + 2 * x * y * sp.cos(x) ** 2 - sp.sin(x + y) / 3
    poly = ring_polynomial(expr, GENS)
    for v in (x, y, a):
        derived = ring_derivative(poly, ring_partials(poly.ring, v)).as_expr()
        assert sp.expand(derived - expr.diff(v)) == 0, v
        assert derived != 0
    assert ring_partials(poly.ring, sp.Symbol("z")) == {}


def test_derivative_of_a_reduced_polynomial_stays_reduced():
    """With ``sines``, the derivative of a polynomial with at most one power of each sine is
    formed reduced (``sin^2 = 1 - cos^2`` where a cosine's derivative meets its sine): the same
    as reducing the plain derivative, and never a sine squared."""
    gens = [sp.sin(x), sp.sin(y), sp.cos(x), sp.cos(y), a]
    expr = a * sp.sin(x) * sp.cos(x) ** 3 * sp.sin(y) + sp.cos(x) * sp.cos(y) ** 2 - 2 * sp.sin(x)
    poly = reduce_sines(ring_polynomial(expr, gens), 2)
    for v in (x, y):
        partials = ring_partials(poly.ring, v)
        reduced = ring_derivative(poly, partials, sines=2)
        assert reduced == reduce_sines(ring_derivative(poly, partials), 2), v
        assert all(e[0] <= 1 and e[1] <= 1 for e in reduced.keys())
        assert sp.expand(reduce_pythagorean(reduced.as_expr() - expr.diff(v))) == 0


def test_derivatives_times_velocities_summed_in_place():
    """``added_derivative`` adds ``d poly / d v`` times a generator (``times``) to the terms it
    is given: a sum ``sum_v w_v dp/dv`` in one dictionary, the same as multiplying each
    derivative by its velocity and adding (partials scaled beforehand scale the derivative)."""
    u, w = sp.symbols("u w", real=True)
    gens = [sp.sin(x), sp.sin(y), sp.cos(x), sp.cos(y), a, u, w, x, y]
    expr = a * sp.sin(x) * sp.cos(y) ** 3 + sp.cos(x) ** 2 * sp.sin(y) - x * y / 5
    poly = ring_polynomial(expr, gens)
    ring = poly.ring
    terms = {(0, 0, 0, 0, 1, 0, 0, 0, 0): ring.domain.convert(7)}  # 7 a: kept
    for v, times in ((x, 5), (y, 6)):
        added_derivative(terms, poly, ring_partials(ring, v), 2, times=times)
    by_hand = 7 * a + u * expr.diff(x) + w * expr.diff(y)
    summed = ring.zero.new({e: c for e, c in terms.items() if c})
    assert sp.expand(summed.as_expr() - by_hand) == 0
    derivatives = [ring_derivative(poly, ring_partials(ring, v), 2) for v in (x, y)]
    assert summed == ring(7 * a) + ring(u) * derivatives[0] + ring(w) * derivatives[1]
    twice = {i: (j, 2 * f) for i, (j, f) in ring_partials(ring, x).items()}
    assert ring.zero.new(added_derivative({}, poly, twice, 2)) == 2 * derivatives[0]


def test_a_derivative_outside_the_ring_is_refused():
    poly = ring_polynomial(sp.sin(x), [sp.sin(x), x])  # no cos(x) among the generators
    with pytest.raises(ValueError, match="not in the ring"):
        ring_partials(poly.ring, x)


def test_rational_polynomials_over_the_integers():
    gens = [sp.sin(x), sp.cos(x), a]
    rational = [ring_polynomial(sp.Rational(1, 6) * a * sp.sin(x) - sp.Rational(3, 4), gens)]
    rational.append(ring_polynomial(sp.Rational(2, 9) * sp.cos(x) ** 2, gens))
    integral, d = over_the_integers(rational)
    assert d == 36 and integral[0].ring.domain == sp.ZZ
    assert [p.as_expr() for p in integral] == [6 * a * sp.sin(x) - 27, 8 * sp.cos(x) ** 2]
    floats = [ring_polynomial(sp.Float(0.5) * a, gens, floats=True)]
    assert over_the_integers(floats) == (floats, 1)  # another domain: as they are


def test_zero_angle_is_substitution():
    expr = a * sp.sin(x) * sp.cos(y) + sp.cos(x) ** 2 * sp.sin(y) + 3 * sp.cos(x) - a
    gens = [sp.sin(x), sp.sin(y), sp.cos(x), sp.cos(y), a]
    poly = ring_polynomial(expr, gens)
    assert at_zero_angle(poly, x).as_expr() == sp.expand(expr.subs(x, 0))
    assert at_zero_angle(poly, sp.Symbol("z")) == poly  # not an angle of the ring


def test_rate_at_zero_angle_is_the_derivative_there():
    expr = a * sp.sin(x) * sp.cos(x) ** 2 * sp.cos(y) + sp.cos(x) ** 3 * sp.sin(y) - 2 * sp.sin(x)
    expr += 3 * a * sp.sin(x) * sp.sin(y) + sp.cos(x) - a
    gens = [sp.sin(x), sp.sin(y), sp.cos(x), sp.cos(y), a]
    poly = ring_polynomial(expr, gens)
    expected = sp.expand(sp.diff(expr, x).subs(x, 0))
    assert expected != 0 and rate_at_zero_angle(poly, x).as_expr() == expected
    assert rate_at_zero_angle(poly, sp.Symbol("z")) == poly.ring.zero  # no such angle: constant
    with pytest.raises(ValueError, match="not the canonical form"):
        rate_at_zero_angle(ring_polynomial(sp.sin(x) ** 2 * a, gens), x)


@pytest.mark.parametrize("name", ["paper", "arm4dof"])
def test_rows_of_49_are_the_expanded_model(name):
    """Row i of eq. 49 times Gp_i, formed in the ring from the momenta, against the same row
    from the expression trees of the reference-velocity model (M mu_dot + C mu + g with C from
    the Christoffel symbols), both in canonical form: the same polynomial, term by term."""
    m = derive_model(name)
    syms, ref, n = m.symbols, m.reference, len(m.symbols.q)
    zero_yaw = {syms.q[3]: 0}
    dyn = m.dynamics
    atoms = trigonometric_atoms(substitute(list(dyn.Mbar_expanded) + list(dyn.gbar), zero_yaw))
    shifts = _shifts(atoms, syms.q)
    row, _, denominator = _rows_of_49(syms, dyn.Mbar_expanded, dyn.gbar, m.T_dot, shifts)
    assert row(0).ring.domain == sp.ZZ  # over the integers, times the rationals' denominator
    mu, mu_dot = sp.Matrix(syms.mu), sp.Matrix(syms.mu_dot)
    trees = ref.M * mu_dot + ref.C_expanded * mu + ref.g
    for i in range(n):
        expected = _canonical_polynomials([sp.expand(syms.gains["Gp"][i] * trees[i])], {})[0][0]
        assert sp.expand(row(i).as_expr() / denominator) == expected.as_expr(), (name, i)
        assert row(i) != 0


def test_christoffel_symbols_from_the_ring_are_the_expanded_trees():
    """Each Christoffel symbol's cheapest form with its polynomial from the ring's derivatives
    of Mbar, against the same with the symbol's tree expanded (the route it replaced)."""
    desc = load_description("arm4dof")
    syms = model_symbols(desc)
    Mbar = dynamics.mass_matrix(desc, syms, kinematics(desc, syms))
    state = frozenset(syms.state())
    symbols = dynamics.christoffel_symbols(Mbar, syms)
    assert sum(value != 0 for value in symbols.values()) > 50
    dM = [Mbar.diff(q) for q in syms.q]
    for (k, i, j), value in symbols.items():
        tree = (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) / 2
        assert value == cheapest(tree, state), (k, i, j)
