"""amgen's CSE (``amgen.codegen.cse``) is SymPy's ``cse(order="none")``, argument for argument.

The generated files depend on every detail of SymPy's result: which subexpressions become
temporaries, in which order, and the order of each sum's and product's arguments. So each
comparison is of the trees with their arguments in order (``srepr`` would sort them), not of
values, on random expressions built to exercise what the shortcuts replace: products with
negative, rational and float coefficients, sums with as many terms with a minus as without
(SymPy then compares sort keys), reciprocals, sines and cosines, and subexpressions shared
within and between expressions.
"""

import sympy as sp
from amgen.derive.simplify import _ARGS_ORDER, assembled, substitute, terms_order
from conftest import expression_trees, structure
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from amgen.codegen.cse import cse
from amgen.codegen.order import minus_leads

_SYMBOLS = sp.symbols("q0 q1 q2 k0 k1", real=True)
_NUMBERS = st.one_of(
    st.integers(-3, 3).map(sp.Integer),
    st.tuples(st.integers(-5, 5), st.integers(2, 4)).map(lambda p: sp.Rational(*p)),
    st.sampled_from([sp.Float(0.5), sp.Float(-1.25)]),
)
_LEAVES = st.one_of(st.sampled_from(_SYMBOLS), _NUMBERS)
_EXPRESSIONS = expression_trees(_LEAVES, st.integers(-2, 3))


@st.composite
def _sharing(draw):
    """Expressions built from a few common parts, so that some parts repeat."""
    parts = draw(st.lists(_EXPRESSIONS, min_size=1, max_size=4))
    part = st.sampled_from(parts)
    term = st.tuples(_NUMBERS, part, part).map(lambda t: t[0] * t[1] * t[2])
    sums = st.lists(term, min_size=1, max_size=4).map(lambda ts: sp.Add(*ts))
    return draw(st.lists(st.one_of(part, sums), min_size=1, max_size=4))


def _temporaries():
    """Named as amgen names them: before the inputs in SymPy's order, so that a subexpression
    that becomes a temporary moves within its sum or product."""
    return sp.numbered_symbols("_cse", real=True)


def _sympys(exprs):
    return sp.cse(exprs, symbols=_temporaries(), order="none")


def _ours(exprs):
    return cse(exprs, _temporaries())


def _same(result, reference):
    (found, reduced), (found_ref, reduced_ref) = result, reference
    assert [(str(s), structure(e)) for s, e in found] == [
        (str(s), structure(e)) for s, e in found_ref
    ]
    assert [structure(e) for e in reduced] == [structure(e) for e in reduced_ref]


@settings(max_examples=400, deadline=None)
@given(_sharing())
def test_cse_is_sympys_argument_for_argument(exprs):
    _same(_ours(exprs), _sympys(exprs))


_POSITIVE = st.one_of(
    st.integers(1, 3).map(sp.Integer),
    st.tuples(st.integers(1, 5), st.integers(2, 4)).map(lambda p: sp.Rational(*p)),
    st.just(sp.Float(0.5)),
)
_FACTOR = st.one_of(
    st.tuples(st.sampled_from(_SYMBOLS), st.integers(-1, 2)).map(lambda p: p[0] ** p[1]),
    st.sampled_from(_SYMBOLS).map(sp.sin),
    st.sampled_from(_SYMBOLS[:2]).map(lambda q: sp.cos(q + 1)),
)
_MONOMIAL = st.lists(_FACTOR, min_size=1, max_size=3).map(lambda fs: sp.Mul(*fs))


_ARGUMENTS = st.sampled_from([*_SYMBOLS, sp.sin(_SYMBOLS[0]), 2 * _SYMBOLS[1], _SYMBOLS[2] ** 2])


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.sets(_ARGUMENTS, min_size=2, max_size=6), min_size=2, max_size=8),
    st.booleans(),
)
def test_shared_arguments_are_sympys(argument_sets, products):
    """Many sums (or products) sharing subsets of their arguments: SymPy's matching of shared
    arguments, the smallest matches first, each shared part once."""
    combine = sp.Mul if products else sp.Add
    _same(*(f([combine(*args) for args in argument_sets]) for f in (_ours, _sympys)))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(_POSITIVE, _MONOMIAL), min_size=1, max_size=3), st.data())
def test_minus_leads_is_sympys_choice_between_a_sum_and_its_negation(positive, data):
    """On a tie of terms with and without a minus, ``Add.could_extract_minus_sign`` compares
    the sort keys of the sum and of its negation; ``minus_leads`` reads the first term."""
    negative = data.draw(
        st.lists(st.tuples(_POSITIVE, _MONOMIAL), min_size=len(positive), max_size=len(positive))
    )
    expr = sp.Add(*[c * m for c, m in positive], *[-c * m for c, m in negative])
    assume(expr.is_Add)
    minus = sum(1 for a in expr.args if a.could_extract_minus_sign())
    assume(2 * minus == len(expr.args))
    leads = minus_leads(expr)
    assume(leads is not None)
    assert leads == expr.could_extract_minus_sign()


def test_the_shortcuts_by_hand():
    q0, q1, q2, k0, _ = _SYMBOLS
    tie = q0 - q1  # one term with a minus, one without: SymPy's sort keys decide
    assert minus_leads(tie) is False and minus_leads(q1 - q0) is True
    assert minus_leads(q0 - 1) is None  # two terms with a number: SymPy's own order
    exprs = [
        -2 * q0 * q1 + k0 * (q1 - q2),  # a negative coefficient
        (q1 - q2) * sp.sin(q0) / (q0 * q1 - 3),  # a reciprocal, the sum again
        q2 - q1 + sp.cos(q0) * q1 - k0,  # a tie: two terms with a minus of four
        sp.sin(q0) * (q0 * q1 - 3) ** 2,
        k0 * (q0 - q1) ** 3 * (q1 - q0) ** 2,  # both powers become powers of one temporary
        sp.sin(q0 - q1),
        k0 * q0 * (q2 - q1),  # -(q1 - q2): a product again, its minus goes to the front
        sp.cos(q1 - q2),
        q0 * (-2 * q0 - 2 * q1) + q0 * (2 * q0 + 2 * q1),  # x*t - x*t: the two terms cancel
        k0 / (q0 + q2) ** 2 + q1 * (q0 + q2) ** 2,  # 1/u**2 is 1/(u**2): u**2 is shared
    ]
    _same(_ours(exprs), _sympys(exprs))


def test_a_renaming_keeps_the_order_of_non_commuting_factors():
    a, b = sp.symbols("a b", commutative=False)
    q0 = _SYMBOLS[0]
    rule = {q0: sp.Symbol("_t", real=True), a: sp.Symbol("z", commutative=False)}
    exprs = [q0 * a * b, b * a * q0 + q0]
    assert [structure(e) for e in substitute(exprs, rule)] == [
        structure(e.xreplace(rule)) for e in exprs
    ]


def test_what_it_leaves_to_sympy_gets_sympys_result():
    """A product of non-commuting factors or a tree with an infinite number in it goes to SymPy.
    (SymPy's sum ``zoo*q0 + zoo*q0`` is the product ``2*zoo*q0``, whose constructor drops the 2
    when it is rebuilt.)"""
    a, b = sp.symbols("a b", commutative=False)
    q0 = _SYMBOLS[0]
    q1 = _SYMBOLS[1]
    for exprs in (
        [a * b + q0, (a * b + q0) * a],
        [q0 * q1 * a * b, q0 * q1 * _SYMBOLS[3], q0 * q1 * a + 1],
        [sp.zoo * q0 + 1, sp.sin(sp.zoo * q0 + 1)],
        [sp.zoo * q0 + sp.zoo * q0, sp.zoo * q0 + sp.zoo * q0 - 2 * q0],
    ):
        _same(_ours(exprs), _sympys(exprs))


_NAMES = st.sampled_from(["_t0", "_t1", "a", "k1", "q1", "z"])


@settings(max_examples=300, deadline=None)
@given(_sharing(), st.lists(_NAMES, min_size=len(_SYMBOLS), max_size=len(_SYMBOLS)))
def test_a_renaming_rebuilds_what_the_constructors_build(exprs, names):
    """``substitute`` with symbols for values sorts the sums and products it rebuilds
    (``simplify.rebuilt``, shared with the CSE) instead of calling their constructors: the same
    trees as ``xreplace``, names before and after the old ones in SymPy's order, and two symbols
    renamed to one (whose terms and powers then combine) included."""
    rule = {q: sp.Symbol(n, real=True) for q, n in zip(_SYMBOLS, names)}
    exprs += [sp.zoo * _SYMBOLS[0] + sp.zoo * _SYMBOLS[0]]  # 2*zoo*q0: see the CSE's test above
    assert [structure(e) for e in substitute(exprs, rule)] == [
        structure(e.xreplace(rule)) for e in exprs
    ]


_ANY_ARGUMENT = st.one_of(
    _EXPRESSIONS,
    _NUMBERS,
    st.sampled_from([sp.sqrt(2), sp.sqrt(3), sp.S.One, sp.S.Zero, sp.S.NegativeOne, sp.zoo]),
)


@settings(max_examples=500, deadline=None)
@given(st.lists(_ANY_ARGUMENT, max_size=5), st.booleans())
def test_assembled_is_the_constructors_sum_or_product(args, products):
    """``simplify.assembled`` (sorting instead of ``Add.flatten`` / ``Mul.flatten`` where no
    argument combines; the lifting of prepared constants and ``rebuilt`` use it) builds what the
    constructor builds: arguments that combine, repeat, nest, distribute or are numbers
    included."""
    cls = sp.Mul if products else sp.Add
    assert structure(assembled(cls, args)) == structure(cls(*args))


def test_assembled_by_hand():
    q0, q1, q2, k0, _ = _SYMBOLS
    one, two, three = sp.S.One, sp.Integer(2), sp.Integer(3)
    for cls, args in [
        (sp.Mul, [two, q0 + q1]),  # distributed: 2*q0 + 2*q1
        (sp.Mul, [-one, q0 - q1]),
        (sp.Mul, [sp.sqrt(2), sp.sqrt(3), q0]),  # sqrt(6)*q0
        (sp.Mul, [q0, q0**-1, k0]),
        (sp.Mul, [k0, q0 * q1]),  # flattened
        (sp.Add, [q0, two * q0, k0]),  # collected
        (sp.Add, [one, sp.sqrt(2), q0]),
        (sp.Add, [q2 * q1, k0, -three]),  # only sorted
        (sp.Mul, [q2, sp.sin(q1), k0, sp.Rational(-1, 2)]),
    ]:
        assert structure(assembled(cls, args)) == structure(cls(*args)), (cls, args)


@settings(max_examples=500, deadline=None)
@given(st.lists(_ANY_ARGUMENT, max_size=5), st.lists(_ANY_ARGUMENT, min_size=1, max_size=8))
def test_terms_order_sorts_as_sympys_compare(factors, others):
    """``simplify.terms_order`` (integer keys from ranks) sorts a sum's terms as ``Add`` sorts
    them with ``Basic.compare``: products of any arguments (numbers, sums, other products'
    factors) among themselves and among terms of other classes."""
    terms = [t for t in {sp.Mul(*factors[i:]) for i in range(len(factors))} | set(others)]
    terms = [t for t in terms if not t.is_Number]
    assume(terms)
    assert sorted(terms, key=terms_order(terms)) == sorted(terms, key=_ARGS_ORDER)
