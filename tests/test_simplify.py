"""The rewrite choice of ``derive/simplify.py`` on expressions small enough to count by hand.

State symbols x, y; parameters a, b. ``state_cost`` counts operations on the state only: a
parameter-only factor or term is one prepared constant, so combining it costs one operation.
"""

import pytest
import sympy as sp
from amgen.derive import simplify
from amgen.derive.simplify import (
    cheapest,
    collect_monomials,
    factored_sum,
    monomial_sum,
    pull_common_factors,
    pythagorean_monomials,
    ring_polynomial,
    shared_state_cost,
    state_cost,
)
from conftest import expression_trees, reduce_pythagorean, structure
from hypothesis import given, settings
from hypothesis import strategies as st
from sympy.polys.domains import EX, QQ
from sympy.polys.rings import PolyRing

x, y = sp.symbols("x y", real=True)
a, b = sp.symbols("a b", real=True)
STATE = frozenset({x, y})


def test_state_cost_counted_by_hand():
    assert state_cost(a * b + a**2, STATE) == 0  # parameters only: prepared, free at run time
    assert state_cost(x, STATE) == 0
    assert state_cost(a * x, STATE) == 1  # k*x
    assert state_cost(a * b * x, STATE) == 1  # still one prepared constant k = a*b
    assert state_cost(x * y, STATE) == 1
    assert state_cost(a * x * y, STATE) == 2  # k*x*y
    assert state_cost(a * x + b * x, STATE) == 3  # k0*x + k1*x
    assert state_cost(x + a + b, STATE) == 1  # x + k
    assert state_cost(y**2, STATE) == 1  # y*y
    assert state_cost(1 / x, STATE) == 1  # 1/x
    assert state_cost(x**-2, STATE) == 2  # 1/(x*x)
    assert state_cost(sp.sin(x), STATE) == 1
    assert state_cost(sp.sin(x) ** 2, STATE) == 2  # s = sin(x); s*s
    assert state_cost(a * sp.sin(x + y), STATE) == 3  # k*sin(x + y)


def test_shared_state_cost_counts_a_repeated_subexpression_once():
    s = sp.sin(x + y)
    assert state_cost(a * s + b * s * x, STATE) == 8  # both sines and both sums counted
    assert shared_state_cost([a * s + b * s * x], STATE) == 6  # x + y and its sine once
    assert shared_state_cost([a * s, b * s], STATE) == 4  # shared between expressions too
    assert shared_state_cost([a * b, x], STATE) == 0
    assert shared_state_cost([x**-2 + y**2], STATE) == 4  # 1/(x*x) + y*y


def test_collect_monomials():
    assert collect_monomials(3 * a * b * x * y**2, STATE) == 3 * a * b * x * y**2
    collected = collect_monomials((a + x) * (b + x), STATE)  # a*b + (a + b)*x + x**2
    assert sp.expand(collected - (a * b + (a + b) * x + x**2)) == 0
    assert set(sp.Add.make_args(collected)) == {a * b, (a + b) * x, x**2}


def test_cheapest_collects_parameter_coefficients():
    # a*x + b*x costs 3 on the state; (a + b)*x costs 1 (k*x with k = a + b prepared)
    assert cheapest(a * x + b * x, STATE) == (a + b) * x


def test_cheapest_pulls_out_a_factor_common_to_all_terms():
    # a*x*y + b*x*y**2: 2 + 3 + 1 = 6 operations; x*(a*y + b*y**2): 1 + (1 + 2 + 1) = 5
    expr = a * x * y + b * x * y**2
    assert state_cost(expr, STATE) == 6
    assert pull_common_factors(expr) == x * (a * y + b * y**2)
    best = cheapest(expr, STATE)
    assert best == x * (a * y + b * y**2) and state_cost(best, STATE) == 5


def test_cheapest_breaks_a_tie_on_the_state_by_the_operations_in_all():
    # a*x*(b + c) as built and collected, (a*b + a*c)*x, both cost 1 on the state (k*x); in
    # all, 3 operations against 4: the form as built, though the collected one comes first
    c = sp.Symbol("c", real=True)
    built, collected = a * x * (b + c), (a * b + a * c) * x
    assert state_cost(built, STATE) == state_cost(collected, STATE) == 1
    assert state_cost(built, None) == 3 and state_cost(collected, None) == 4
    assert collect_monomials(built, STATE) == collected
    assert cheapest(built, STATE) == built


def test_cheapest_keeps_the_form_as_built_when_expanding_costs_more():
    # a*(x + y): 2 operations; expanded a*x + a*y: 3 (and pulling a out again gives back 2)
    assert state_cost(sp.expand(a * (x + y)), STATE) == 3
    assert cheapest(a * (x + y), STATE) == a * (x + y)
    assert cheapest(a * x + a * y, STATE) == a * (x + y)


def test_cheapest_uses_the_pythagorean_identity_only_when_asked():
    # a*sin(x)**2 + a*cos(x)**2 + b*x: 3 + 3 + 1 + 2 = 9; exactly a + b*x: 2
    expr = a * sp.sin(x) ** 2 + a * sp.cos(x) ** 2 + b * x
    assert state_cost(expr, STATE) == 9
    plain = cheapest(expr, STATE)
    assert state_cost(plain, STATE) == 9 and sp.expand(plain - expr) == 0
    assert reduce_pythagorean(expr) == a + b * x
    assert cheapest(expr, STATE, pythagorean=True) == a + b * x


def test_pythagorean_monomials_in_the_ring_equal_the_tree_route():
    """The ring route of ``cheapest``'s Pythagorean candidate against the expression-tree route
    (expand, rewrite each even sine power, expand again, collect): the same expression, term for
    term, on odd and even sine powers, a sine whose cosine is absent, a sine of a sum, floats."""
    s, c = sp.sin(x), sp.cos(x)
    for expr in (
        a * s**2 + a * c**2 + b * x,
        (a * s + b * c) ** 4 * y + s**3 * sp.cos(y),
        a * sp.sin(y) ** 2 * (x + b),  # cos(y) appears only after the rewrite
        (sp.sin(x + y) * a + b) ** 3 - a * sp.cos(x + y) ** 2 * s**5,
        sp.Float(0.3) * a * (s * y + c) ** 2,
    ):
        tree = collect_monomials(reduce_pythagorean(expr), STATE)
        assert pythagorean_monomials(expr, STATE) == tree, expr


def test_cheapest_leaves_parameter_only_expressions_alone():
    expr = a * (a + b)
    assert cheapest(expr, STATE) is expr


def test_collect_monomials_keeps_floating_point_numbers_as_they_are():
    # a rational ring would turn 0.3 into 3/10; the expansion must keep the float
    collected = collect_monomials(sp.Float(0.3) * a * (x + 1) ** 2, STATE)
    assert collected == sp.Float(0.3) * a * x**2 + sp.Float(0.6) * a * x + sp.Float(0.3) * a
    assert collected.has(sp.Float) and not collected.has(sp.Rational(3, 10))


def test_floating_point_coefficients_keep_exact_rational_terms_exact():
    poly = ring_polynomial(sp.Float(0.5) * x * (x + 1) + y / 3, [x, y])
    coefficients = {m: poly.ring.domain.to_sympy(c) for m, c in poly.terms()}
    assert coefficients == {(2, 0): sp.Float(0.5), (1, 0): sp.Float(0.5), (0, 1): sp.Rational(1, 3)}


_number_leaves = st.one_of(
    st.floats(-4, 4, allow_nan=False, width=32).map(sp.Float),
    st.tuples(st.integers(-5, 5), st.integers(1, 4)).map(lambda p: sp.Rational(*p)),
)


@settings(max_examples=200, deadline=None)
@given(expression_trees(st.one_of(st.sampled_from([x, y, a]), _number_leaves), st.integers(2, 3)))
def test_floating_point_coefficients_are_those_of_sympys_expression_domain(expr):
    """With a Float in the expression the ring's coefficients are raw SymPy numbers (``EXRAW``):
    the same numbers, bit for bit, as SymPy's ``EX`` domain, which cancels, expands and asks the
    assumptions about every coefficient it forms (hextilt imported unsnapped reached
    the polynomial limit in 524 s over EX, in 237 s over EXRAW)."""
    gens = simplify.leaves(expr)
    with pytest.MonkeyPatch.context() as patch:  # the same conversion, over EX
        patch.setattr(
            simplify, "PolyRing", lambda g, domain: PolyRing(g, QQ if domain == QQ else EX)
        )
        reference = ring_polynomial(expr, gens)
    poly = ring_polynomial(expr, gens)
    assert {m: poly.ring.domain.to_sympy(c) for m, c in poly.terms()} == {
        m: reference.ring.domain.to_sympy(c) for m, c in reference.terms()
    }


def test_every_rewrite_is_exact():
    expr = (a * sp.sin(x) + b) * (sp.cos(y) - a * x) + a * sp.sin(x) ** 2 * y
    collected = collect_monomials(expr, STATE)
    for form in (
        cheapest(expr, STATE),
        cheapest(expr, STATE, pythagorean=True),
        collected,
        pull_common_factors(collected),
    ):
        values = {x: 0.3, y: -1.1, a: 2.5, b: 0.7}
        assert abs(float(form.subs(values)) - float(expr.subs(values))) < 1e-12


def test_factored_sum_pulls_out_the_most_shared_factor_first_by_hand():
    s, c = sp.sin(x), sp.cos(x)
    terms = [a * s * y, 3 * s * c**2, s * y * c, y * c**2, x]
    factored = factored_sum(terms)
    # y is in three products of two or more factors, s in three, c**2 in two (a power is a factor
    # of its own): a tie between s and y goes to the first in SymPy's order, then y, then c**2
    first = min((s, y), key=sp.default_sort_key)
    assert first == y
    assert factored == y * (c**2 + s * (a + c)) + 3 * s * c**2 + x
    assert sp.expand(factored - sp.Add(*terms)) == 0


_FACTORS = [x, y**3, a, b**2, sp.sin(x), sp.cos(x) ** 2]  # of distinct bases, as a monomial's


def _rebuilt(e):
    """``e`` with every sum and product built again by its constructor."""
    return e.func(*map(_rebuilt, e.args)) if e.args else e


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(-3, 3).filter(bool),
            st.sets(st.sampled_from(_FACTORS), max_size=len(_FACTORS)),
        ),
        max_size=12,
    )
)
def test_factored_products_are_built_as_their_constructors_build_them(products):
    """The factoring builds its sums and products without SymPy's constructors
    (``simplify.assembled``); each is the tree its constructor makes of its arguments, and the
    sum is the products' sum. Products may repeat, and their terms combine."""
    factored = simplify.factored_products([(sp.Integer(n), tuple(fs)) for n, fs in products])
    assert structure(factored) == structure(_rebuilt(factored))
    assert sp.expand(factored - sum(n * sp.Mul(*fs) for n, fs in products)) == 0


def test_factored_sum_keeps_products_with_a_single_factor_and_unshareable_factors():
    assert factored_sum([2 * x, 3 * x]) == 5 * x  # no product to save
    assert factored_sum([x * y, x * sp.sin(y)], lambda f: f.is_Symbol) == x * (y + sp.sin(y))
    assert factored_sum([x * sp.sin(y), y * sp.sin(y)], lambda f: f.is_Symbol) == (
        x * sp.sin(y) + y * sp.sin(y)
    )
    assert factored_sum([]) == 0


def test_factored_sum_is_exact_and_cheaper_on_a_random_polynomial():
    import random

    rng = random.Random(7)
    leaves_ = [x, y, sp.sin(x), sp.cos(y), a]
    terms = {
        sp.Mul(*rng.sample(leaves_, rng.randint(1, 4))) * rng.randint(-3, 3) for _ in range(40)
    }
    expanded = sp.Add(*terms)
    factored = factored_sum(sp.Add.make_args(expanded))
    assert sp.expand(factored - expanded) == 0
    assert sp.count_ops(factored) < sp.count_ops(expanded)  # each factor pulled out saves one


_PARAMETERS = [sp.Symbol(n, real=True) for n in ("m1", "l2", "I3_xx", "Gp_0", "_c")]
_X_DOT = sp.Symbol("x_dot", real=True)
# leaves as the ring gives them, and two it does not (to reach the products SymPy rewrites): a sum,
# and a power of a base that another leaf has too
_STATE_LEAVES = [sp.sin(x), sp.cos(x), sp.cos(y), y, _X_DOT, x + y, 1 / _X_DOT]
_number = st.one_of(
    st.integers(-3, 3).map(sp.Integer),
    st.tuples(st.integers(-5, 5), st.integers(1, 4)).map(lambda p: sp.Rational(*p)),
    st.sampled_from([sp.Float(1.0), sp.Float(-0.25), sp.sqrt(2)]),
)
_parameter_power = st.tuples(st.sampled_from(_PARAMETERS), st.integers(-2, 3)).map(
    lambda p: p[0] ** p[1]
)
_parameter_term = st.tuples(_number, st.lists(_parameter_power, max_size=3)).map(
    lambda p: sp.Mul(p[0], *p[1])
)
_coefficient = st.lists(_parameter_term, min_size=1, max_size=3).map(lambda ts: sp.Add(*ts))
_state_powers = st.lists(
    st.tuples(st.sampled_from(_STATE_LEAVES), st.integers(1, 3)),
    max_size=4,
    unique_by=lambda p: p[0],
).map(lambda ps: tuple(b**e for b, e in ps))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(_state_powers, _coefficient), max_size=6, unique_by=lambda t: t[0]))
def test_monomial_sum_builds_what_sympys_constructors_build(terms):
    """The collected sums are built without ``Mul.flatten`` (``simplify._canonical_product``):
    the very expressions SymPy builds, their arguments in its order (a product with a shared base
    or a number times one sum goes to SymPy; a ``sqrt(2)`` in a coefficient is one more factor)."""
    built = monomial_sum(terms)
    reference = sp.Add(*[sp.Mul(c, *factors) for factors, c in terms if c != 0])
    assert built == reference
    assert [t.args for t in sp.Add.make_args(built)] == [
        t.args for t in sp.Add.make_args(reference)
    ]


def test_equal_expressions_are_converted_once_each_result_its_own(monkeypatch):
    """``pythagorean_polynomials`` converts each distinct expression once (a symmetric matrix's
    entries come twice) and gives every position an element of its own, equal to the one
    converted, in the ring of all of them."""
    entry = (sp.sin(x) ** 3 * a + sp.cos(y) / 3) ** 2
    other = sp.cos(x) * sp.sin(y) * b
    converted = []
    original = simplify.ring_polynomial

    def counted(expr, *args):
        converted.append(expr)
        return original(expr, *args)

    monkeypatch.setattr(simplify, "ring_polynomial", counted)
    zero = sp.Integer(0)
    polys, k = simplify.pythagorean_polynomials([entry, other, entry, zero, zero], (a,))
    assert converted == [entry, other, 0] and k == 2
    distinct, _ = simplify.pythagorean_polynomials([entry, other, zero], (a,))
    assert [dict(p) for p in polys] == [dict(distinct[i]) for i in (0, 1, 0, 2, 2)]
    assert polys[0] is not polys[2] and polys[0].ring is distinct[0].ring
    assert dict(polys[0]) and dict(polys[1])  # not the zero polynomial
