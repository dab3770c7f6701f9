"""``derive/calculus.py`` builds the very expressions SymPy builds (structural equality, not
only mathematical), without SymPy's assumption queries: by hand, and on arm4dof's trees (an
expanded mass matrix and the nested Newton-Euler Cbar q_dot)."""

import itertools

import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.calculus import cross, derivative, matrix_derivative, product
from amgen.derive.simplify import substitute

x, y, z = sp.symbols("x y z", real=True)
a, b = sp.symbols("a b", real=True)


@pytest.fixture(scope="module")
def arm4dof():
    return derive_model("arm4dof")


@pytest.mark.parametrize(
    "expr, expected",
    [
        (x**3, 3 * x**2),
        (a * x * y, a * y),
        (sp.sin(2 * x + y), 2 * sp.cos(2 * x + y)),
        (sp.cos(x) ** 2, -2 * sp.sin(x) * sp.cos(x)),
        (a / (b + x), -a / (b + x) ** 2),
        (y * z + a, sp.Integer(0)),
        (sp.exp(a * x), a * sp.exp(a * x)),  # not a polynomial-trigonometric node: SymPy's rule
        (x**y, x**y * y / x),  # a symbolic exponent free of x: still the constant-exponent rule
    ],
)
def test_derivative_by_hand(expr, expected):
    assert sp.expand(derivative(expr, x) - expected) == 0
    assert derivative(expr, x) == expr.diff(x)


def test_derivative_of_a_varying_exponent_is_sympys():
    assert derivative(x**x, x) == (x**x).diff(x)


def test_derivative_equals_sympy_on_a_mass_matrix(arm4dof):
    q = arm4dof.symbols.q
    Mbar = arm4dof.dynamics.Mbar
    for qi in q:
        assert matrix_derivative(Mbar, qi) == Mbar.diff(qi)


def test_derivative_equals_sympy_on_nested_newton_euler_forces(arm4dof):
    forces = arm4dof.dynamics.Cbar_qdot
    assert shared_nodes(forces) < tree_nodes(forces)  # nested: subtrees shared
    for qi in arm4dof.symbols.q[3:5]:
        memo: dict = {}
        for e in forces:
            assert derivative(e, qi, memo) == e.diff(qi)


def shared_nodes(exprs) -> int:
    return len({n for e in exprs for n in sp.preorder_traversal(e)})


def tree_nodes(exprs) -> int:
    return sum(1 for e in exprs for _ in sp.preorder_traversal(e))


def test_product_and_cross_equal_sympys_with_zero_entries():
    entries = [0, 0, x, a * y, sp.sin(x) + b, 0, 1, -z]
    for values in itertools.islice(itertools.permutations(entries, 6), 0, 400, 37):
        A = sp.Matrix(2, 3, values)
        B = sp.Matrix(3, 2, values[::-1])
        assert product(A, B) == A * B
        u, v = sp.Matrix(values[:3]), sp.Matrix(values[3:])
        assert cross(u, v) == u.cross(v)


def test_product_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match=r"product of \(2, 3\) and \(2, 3\) matrices"):
        product(sp.zeros(2, 3), sp.zeros(2, 3))


def test_substitution_to_zero_equals_xreplace():
    exprs = [sp.sin(x) * (a * y + b) * z, sp.cos(x) * sp.sin(x) + y, (sp.sin(x) + y) * z]
    assert substitute(exprs, {x: 0}) == [e.xreplace({x: 0}) for e in exprs]
    assert substitute(exprs, {x: 0})[0] == 0
