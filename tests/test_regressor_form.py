"""The regressor's canonical form (``derive/regressor.py``), on expressions small enough to
expand by hand: sines and cosines of single coordinates, at most one power of each sine per
term, parameter-only coefficients (eqs. 51-53).

State symbols x, y, v (an angle pair and a velocity); parameters a, b; G the Gp-like gain
that appears as ``1/G``.
"""

import numpy as np
import sympy as sp
from amgen.derive.regressor import _canonical_polynomials
from amgen.derive.simplify import (
    monomial_terms,
    over_the_integers,
    proportional_terms,
    ring_polynomial,
)
from conftest import reduce_pythagorean

x, y, v = sp.symbols("x y v", real=True)
a, b = sp.symbols("a b", real=True)
G = sp.Symbol("G", positive=True)
STATE = frozenset({x, y, v})


def _as_expr(form: dict) -> sp.Expr:
    return sp.Add(*[c * m for m, c in form.items()])


def canonical_form(row: sp.Expr) -> dict:
    """``{state monomial: coefficient}`` of a row's canonical form."""
    terms = monomial_terms(_canonical_polynomials([row], {})[0][0], STATE)
    form = {sp.Mul(*factors): c for factors, c in terms}
    assert len(form) == len(terms)  # each monomial once
    return form


def test_sum_of_angles_and_sine_squares_by_hand():
    # sin(x + y) = sin x cos y + cos x sin y; a sin(x)^2 v = a v - a cos(x)^2 v
    row = b * sp.sin(x + y) + a * sp.sin(x) ** 2 * v
    form = canonical_form(row)
    assert form == {
        sp.sin(x) * sp.cos(y): b,
        sp.cos(x) * sp.sin(y): b,
        v: a,
        sp.cos(x) ** 2 * v: -a,
    }


def test_inverse_gain_stays_in_the_coefficient():
    row = (a * v * sp.cos(x) + b * v) / G
    assert canonical_form(row) == {v * sp.cos(x): a / G, v: b / G}


def test_shifted_angles_by_hand():
    """``shift`` rewrites an angle in its shifted symbol before the expansion: with ``x = u -
    1/3``, ``cos(x + 1/3)`` is ``cos(u)``. A constant that does not cancel stays exact in the
    coefficients, as a sine and cosine reduced like the others: with ``x = u - 1``,
    ``sin(x)^2 = (C sin u - S cos u)^2`` for ``C = cos 1``, ``S = sin 1``, is
    ``C^2 + (1 - 2 C^2) cos(u)^2 - 2 S C sin(u) cos(u)`` (``S^2 = 1 - C^2``)."""
    u = sp.Symbol("u", real=True)
    form = canonical_form_shifted(a * sp.cos(x + sp.Rational(1, 3)), {x: u - sp.Rational(1, 3)})
    assert form == {sp.cos(u): a}
    form = canonical_form_shifted(a * sp.sin(x) ** 2, {x: u - 1})
    C, S = sp.cos(1), sp.sin(1)
    expected = {
        1: a * C**2,
        sp.cos(u) ** 2: a * (1 - 2 * C**2),
        sp.sin(u) * sp.cos(u): -2 * a * S * C,
    }
    assert {m: sp.expand(c) for m, c in form.items()} == {
        m: sp.expand(c) for m, c in expected.items()
    }


def canonical_form_shifted(row: sp.Expr, shift: dict) -> dict:
    state = STATE | {s for v in shift.values() for s in v.free_symbols}
    polys, _ = _canonical_polynomials([row], shift)
    return {sp.Mul(*factors): c for factors, c in monomial_terms(polys[0], state)}


def test_irrational_numbers_stay_exact():
    row = sp.sqrt(2) * a * sp.cos(x + sp.pi / 4)  # = a (cos x - sin x)
    assert canonical_form(row) == {sp.cos(x): a, sp.sin(x): -a}


def test_same_form_as_expanding_the_expression_tree():
    """The polynomial-ring route against the expression-tree route it replaced."""
    row = (a * sp.sin(x) + b * sp.cos(x + y) * v) * (sp.sin(x - y) * v + a) ** 2 / G
    tree = reduce_pythagorean(sp.expand_trig(sp.expand(row)))
    expected: dict = {}
    for term in sp.Add.make_args(tree):
        factors = sp.Mul.make_args(term)
        monomial = sp.Mul(*[f for f in factors if f.free_symbols & STATE])
        coefficient = sp.Mul(*[f for f in factors if not f.free_symbols & STATE])
        expected[monomial] = expected.get(monomial, 0) + coefficient
    form = canonical_form(row)
    assert {m: sp.expand(c) for m, c in form.items()} == {
        m: sp.expand(c) for m, c in expected.items() if sp.expand(c) != 0
    }
    assert sp.expand(_as_expr(form) - tree) == 0


def test_parameter_jacobian_matches_sympy_differentiation():
    from amgen.derive.regressor import parameter_jacobian

    theta = sp.Matrix([a * b / G, (a**2 - 3 * b) / G, sp.sqrt(2) * a / G, sp.Rational(1, 3) * b])
    params, values = (a, b, G), (0.7, -1.3, 250.0)
    expected = sp.lambdify(params, theta.jacobian(params), "numpy")(*values)
    np.testing.assert_allclose(parameter_jacobian(theta, params, values), expected, rtol=1e-14)


def test_canonical_basis_depends_on_the_subspace_only():
    from amgen.derive.regressor import canonical_basis

    rng = np.random.default_rng(1)
    basis = np.linalg.qr(rng.standard_normal((6, 3)))[0].T  # orthonormal rows, a 3-d subspace
    turned = np.linalg.qr(rng.standard_normal((3, 3)))[0] @ basis  # another basis of it
    canonical = canonical_basis(basis)
    np.testing.assert_allclose(canonical_basis(turned), canonical, atol=1e-12)
    np.testing.assert_allclose(canonical @ (np.eye(6) - basis.T @ basis), 0, atol=1e-12)
    pivots = [int(np.flatnonzero(np.isclose(row, 1))[0]) for row in canonical]
    np.testing.assert_allclose(canonical[:, pivots], np.eye(3), atol=1e-12)


def _proportional(expr: sp.Expr, gens, integers: bool = True):
    poly = ring_polynomial(expr, gens)
    if integers:
        (poly,), _ = over_the_integers([poly])
    return poly, proportional_terms(poly, STATE, 3)


def test_proportional_coefficients_are_one_by_hand():
    """``2 a - 4 b`` and ``-a + 2 b`` are one coefficient up to the factor -1/2, ``a`` another;
    each monomial's coefficient is its ratio times its class's (divided by the denominator 3)."""
    expr = (2 * a - 4 * b) * x + (-a + 2 * b) * y * v + a * v + (6 * a - 12 * b) * x * y
    poly, (terms, coefficients) = _proportional(expr, [x, y, v, a, b])
    assert poly.ring.domain == sp.ZZ
    found = {sp.Mul(*factors): (k, ratio) for factors, k, ratio in terms}
    assert len(coefficients) == 2 and len(found) == 4
    assert found[x][0] == found[y * v][0] == found[x * y][0] != found[v][0]
    expected = {f: c / 3 for f, c in {x: 2 * a - 4 * b, y * v: 2 * b - a, v: a}.items()}
    expected[x * y] = (6 * a - 12 * b) / 3
    for monomial, (k, ratio) in found.items():
        assert sp.expand(ratio * coefficients[k] - expected[monomial]) == 0, monomial


def test_proportional_terms_are_the_monomial_terms():
    """On random integer polynomials: the same monomials as :func:`monomial_terms`, each
    coefficient ``ratio * coefficients[k]``; two monomials share k exactly when their
    coefficients are proportional."""
    rng = np.random.default_rng(7)
    monomials = [x, y, v, x * v, y**2, sp.Integer(1)]
    parameter_terms = [a, b, a * b, a**2, sp.Integer(1)]
    for _ in range(30):
        base = [sum(int(rng.integers(-3, 4)) * p for p in parameter_terms) for _ in range(3)]
        expr = (
            sum(int(rng.choice([-2, -1, 1, 3])) * base[int(rng.integers(3))] * m for m in monomials)
            + int(rng.integers(-2, 3)) * a * b**2 * x
        )
        poly, (terms, coefficients) = _proportional(sp.expand(expr), [x, y, v, a, b])
        exact = dict(monomial_terms(poly, STATE, 3))
        assert {factors for factors, _, _ in terms} == set(exact)
        for factors, k, ratio in terms:
            assert ratio.is_Rational and sp.expand(ratio * coefficients[k] - exact[factors]) == 0
        for f1, k1, _ in terms:
            for f2, k2, _ in terms:
                ratio = sp.cancel(exact[f1] / exact[f2])
                assert (k1 == k2) == ratio.is_Rational, (exact[f1], exact[f2])


def test_other_domains_share_only_equal_coefficients():
    """Floating-point coefficients (``EXRAW``): only equal coefficients are one class, ratio 1."""
    expr = sp.Float(0.5) * a * x + a * y + sp.Float(0.5) * a * v
    poly, (terms, coefficients) = _proportional(expr, [x, y, v, a], integers=False)
    assert poly.ring.domain != sp.ZZ
    found = {sp.Mul(*factors): (k, ratio) for factors, k, ratio in terms}
    assert found[x][0] == found[v][0] != found[y][0]
    assert {ratio for _, ratio in found.values()} == {1}
    assert len(coefficients) == 2
