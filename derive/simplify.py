"""Structure-aware simplification: cheap rewrites chosen by their cost at run time.

Subexpressions that depend only on parameters are computed once per parameter set (the generated
"prepared parameters"), so the cost that matters is the number of operations on the *state*
(q, mu, q_dot). Each rewrite below is exact; :func:`cheapest` keeps the form with the lowest
state cost. No blanket ``simplify``: it is slow and its result depends on heuristics.
"""

from __future__ import annotations

import functools
import itertools
import math
import operator
from collections import Counter

import sympy as sp
from sympy.polys.domains import EXRAW, QQ, ZZ
from sympy.polys.polyerrors import CoercionFailed
from sympy.polys.rings import PolyRing

from amgen import limits
from amgen.errors import DerivationTooLarge
from amgen.interning import interned
from amgen.parallel import forked_map

from .calculus import derivative

_ARGS_ORDER = functools.cmp_to_key(sp.Basic.compare)  # how Add and Mul sort their arguments
# where SymPy's sums and products are not what their constructors make of their arguments
# (``zoo*q + zoo*q`` is ``2*zoo*q``, which the constructor makes ``zoo*q``)
NOT_FINITE = frozenset({sp.zoo, sp.oo, -sp.oo, sp.nan})


def substitute(exprs, rule: dict, memo: dict | None = None) -> list:
    """``[e.xreplace(rule) for e in exprs]``, rebuilding each distinct subexpression once:
    derived and CSE'd trees share many subtrees, which ``xreplace`` walks once per path.
    ``memo`` (starting as a copy of ``rule``) may be shared between calls with the same rule.
    Each node is :func:`rebuilt`: by sorting where nothing combines."""
    if memo is None:  # SymPy's numbers for Python's (strict: never text), as nodes are rebuilt
        memo = {k: sp.sympify(v, strict=True) for k, v in rule.items()}  # without sympify
    renaming = all(isinstance(v, sp.Symbol) for v in rule.values())

    def walk(e):
        done = memo.get(e)  # one hash of e (Basic.__hash__ is Python) where `in` and [] take two
        if done is None:
            args = tuple([walk(a) for a in e.args])
            if not renaming and e.is_Mul and any(a == 0 for a in args):
                done = sp.Integer(0)  # exact for finite factors; SymPy asks each is_finite
            else:
                done = rebuilt(e, args)
            memo[e] = done
        return done

    return [walk(e) for e in exprs]


def rebuilt(node: sp.Expr, args: tuple) -> sp.Expr:
    """``node.func(*args)`` for a canonical ``node`` and its arguments, some of them replaced
    (by a renaming, a CSE's temporaries, a substitution). Unchanged arguments give ``node``
    back; a sum or product whose changed arguments are symbols or of the type they were is
    :func:`assembled` (which goes to the constructor where they combine); anything else goes to
    the constructor."""
    old = node.args
    if all(a is b for a, b in zip(args, old)):
        return node
    if (node.is_Add or node.is_Mul) and all(
        a is b or a.is_Symbol or type(a) is type(b) for a, b in zip(args, old)
    ):
        return assembled(node.func, args)
    return node.func(*args)


def assembled(cls, args, key=_ARGS_ORDER) -> sp.Expr:
    """``cls(*args)`` (``sp.Add`` or ``sp.Mul``) for canonical ``args``, built by sorting them
    as the constructor sorts, the number first: that is what ``Add.flatten`` and
    ``Mul.flatten`` return when none of them combine. They would combine, and go to the
    constructor, with two terms of the same product of non-numbers or two factors of the same
    base (both checked), an argument of ``cls`` itself, two numbers or the neutral one, a power
    of a number (``sqrt(2) * sqrt(3)`` is ``sqrt(6)``), a number times one sum (which ``Mul``
    distributes), an infinite number (whose sums and products need not be canonical) or
    non-commuting factors (whose order is theirs). ``key`` sorts the arguments but the number
    (SymPy's order, or ranks in it)."""
    args = tuple(args)
    numbers = [a for a in args if a.is_Number]
    neutral = sp.S.Zero if cls is sp.Add else sp.S.One
    if (
        len(args) < 2
        or len(numbers) > 1
        or (numbers and (numbers[0] is neutral or numbers[0] is sp.S.Zero))
        or (numbers and numbers[0] in NOT_FINITE)  # oo, -oo and nan are numbers, zoo is not
        or (cls is sp.Mul and numbers and len(args) == 2 and any(a.is_Add for a in args))
    ):
        return cls(*args)
    for a in args:  # a loop, not any() over a generator: every sum and product comes here
        if type(a) is cls or a is sp.zoo or not a.is_commutative or (a.is_Pow and a.base.is_number):
            return cls(*args)
    if cls is sp.Add:  # what Add.flatten collects a term by: its factors but the number
        keys = {(a.args[1:] if a.args[0].is_Number else a.args) if a.is_Mul else (a,) for a in args}
    else:  # the base (as_base_exp's, which is the base of a power whose base is no number)
        keys = {a.base if a.is_Pow else a if a.is_Symbol else a.as_base_exp()[0] for a in args}
    if len(keys) < len(args):
        return cls(*args)
    rest = sorted((a for a in args if not a.is_Number), key=key)
    return interned(cls, (*numbers, *rest))


def trigonometric_atoms(exprs) -> set:
    """The sines and cosines in ``exprs``, each distinct subexpression visited once (``atoms``
    walks a shared subtree once per path to it)."""
    found, seen, stack = set(), set(), list(exprs)
    while stack:
        e = stack.pop()
        if e not in seen:
            seen.add(e)
            if isinstance(e, (sp.sin, sp.cos)):
                found.add(e)
            stack.extend(e.args)
    return found


def depends_on(expr: sp.Expr, state: frozenset) -> bool:
    return not expr.free_symbols.isdisjoint(state)


def dependence(state: frozenset | None):
    """``depends_on(e, state)`` remembered per subexpression, each distinct one examined once
    (the derived trees share many subtrees, which ``free_symbols`` walks once per path).
    ``state=None``: whether ``e`` depends on any symbol at all."""
    known: dict = {}

    def on(atom) -> bool:
        return bool(atom.free_symbols) if state is None else depends_on(atom, state)

    def depends(e) -> bool:
        found = known.get(e)
        if found is None:
            found = known[e] = on(e) if e.is_Atom else any(depends(a) for a in e.args)
        return found

    return depends


def _node_cost(e: sp.Expr, depends) -> tuple[int, list]:
    """The operations of node ``e`` itself (which depends on the state), and its arguments whose
    cost comes on top (each depends on the state too), with ``depends(a)`` telling whether ``a``
    depends on the state: a sum or product costs one operation per state-dependent argument
    beyond the first, plus one to combine them with a prepared constant; an integer power its
    repeated products (one division if negative); a function one call."""
    if e.is_Pow and e.exp.is_Integer:
        exponent = int(e.exp)
        return abs(exponent) - 1 + (exponent < 0), [e.base]
    varying = [a for a in e.args if depends(a)]
    if e.is_Add or e.is_Mul:
        return len(varying) - 1 + (len(varying) < len(e.args)), varying
    return 1, varying


def state_cost(expr: sp.Expr, state: frozenset | None) -> int:
    """Operations on the state, counting parameter-only subexpressions as free (prepared); a
    subexpression is counted each time it occurs (:func:`shared_state_cost` counts it once).
    ``state=None``: every operation, the parameters' too."""
    return state_costs(dependence(state))(expr)


def state_costs(depends):
    """:func:`state_cost` as a function of the expression, for the state that ``depends`` (a
    :func:`dependence`) tells, remembering what each subexpression costs: candidate forms of one
    expression share many subtrees, and a subexpression costs the same wherever it occurs."""
    known: dict = {}

    def cost(e) -> int:
        if e.is_Symbol or not depends(e):
            return 0
        return of_dependent(e)

    def of_dependent(e) -> int:  # e depends on the state, and so does each of its ``below``
        found = known.get(e)
        if found is None:
            own, below = _node_cost(e, depends)
            found = known[e] = own + sum(0 if a.is_Symbol else of_dependent(a) for a in below)
        return found

    return cost


def shared_state_cost(exprs, state: frozenset) -> int:
    """:func:`state_cost` of ``exprs`` with each distinct subexpression counted once, as a common
    subexpression elimination would compute it (a lower bound of the code's operations before
    the CSE finds more)."""
    seen: set = set()
    depends = dependence(state)

    def cost(e) -> int:
        if e in seen or e.is_Atom or not depends(e):
            return 0
        seen.add(e)
        own, below = _node_cost(e, depends)
        return own + sum(cost(a) for a in below)

    return sum(cost(e) for e in exprs)


def leaves(expr: sp.Expr) -> list:
    """The leaves of ``expr``'s polynomial skeleton (sums, products, positive integer powers):
    symbols, sines, cosines, other powers; in SymPy's canonical order. Numbers are
    coefficients."""
    found, seen = set(), set()

    def walk(e):
        if e in seen:
            return
        seen.add(e)
        if e.is_Add or e.is_Mul:
            for a in e.args:
                walk(a)
        elif e.is_Pow and e.exp.is_Integer and e.exp > 0:
            walk(e.base)
        elif not e.is_Number:
            found.add(e)

    walk(expr)
    return sorted(found, key=sp.default_sort_key)


@functools.cache
def _ring(gens: tuple, domain) -> PolyRing:
    """The polynomial ring over ``gens``, made once per process: SymPy makes a new one at each
    ``PolyRing(...)``, generating and compiling its monomial operations (50-200 us; the bundled
    robots' generation asks for 1085 rings, 631 of them different)."""
    return PolyRing(gens, domain)


def ring_polynomial(expr: sp.Expr, gens, floats: bool | None = None):
    """``expr`` (a polynomial in ``gens``) in a sparse polynomial ring (``sympy.polys.rings``):
    expanding there is much faster than expanding the expression tree. Rational coefficients,
    or SymPy's numbers as they are (``EXRAW``) when ``expr`` has floating-point ones (or
    ``floats`` says so: polynomials of several expressions in one ring): ``EX`` forms the same
    numbers but cancels, expands and asks the assumptions about each one.

    The polynomials of every subtree are kept (a subtree shared by several paths is converted
    once); more terms held than :func:`amgen.limits.polynomial_terms`, or more term pairs in one
    product or power, is :class:`~amgen.errors.DerivationTooLarge`, before the memory runs out."""
    floats = expr.has(sp.Float) if floats is None else floats
    ring = _ring(tuple(gens), EXRAW if floats else QQ)
    generators = dict(zip(ring.symbols, ring.gens))
    memo: dict = {}  # ``ring.from_expr`` converts a shared subtree once per path to it
    limit, held = limits.polynomial_terms(), 0

    def times(a, b):
        if len(a) * len(b) > limit:
            raise _too_large(f"a product of {len(a)} by {len(b)} terms", limit)
        return a * b

    def power(a, n: int):
        if math.comb(len(a) + n - 1, n) > limit:  # the monomials of degree n in len(a) terms
            raise _too_large(f"the power {n} of {len(a)} terms", limit)
        return a**n

    def convert(e):
        nonlocal held
        done = memo.get(e)
        if done is None:
            done = generators.get(e)
            if done is None:
                done = composed(e)
            memo[e] = done
            held += len(done)
            if held > limit:
                raise _too_large(f"{held} terms in the polynomials of one expansion", limit)
        return done

    def composed(e):
        if e.is_Add:
            return functools.reduce(operator.add, map(convert, e.args))
        if e.is_Mul:
            return functools.reduce(times, map(convert, e.args))
        base, exponent = e.as_base_exp()
        if exponent.is_Integer and exponent > 1:
            return power(convert(base), int(exponent))
        return ring.ground_new(ring.domain.convert(e))

    try:
        return convert(expr)
    except CoercionFailed as error:
        raise ValueError(f"not a polynomial in {gens}: {expr}") from error
    finally:
        memo.clear()  # ``convert`` refers to itself: the garbage collector would free it later


def check_held(polys, what: str) -> None:
    """:class:`~amgen.errors.DerivationTooLarge` if ``polys`` (ring elements formed outside
    :func:`ring_polynomial`, by derivatives and sums) hold more terms than
    :func:`amgen.limits.polynomial_terms`, as an expansion would be refused."""
    limit, held = limits.polynomial_terms(), sum(len(p) for p in polys)
    if held > limit:
        raise _too_large(f"{held} terms in {what}", limit)


def _too_large(what: str, limit: int) -> DerivationTooLarge:
    return DerivationTooLarge(
        f"{what}, more than the limit of {limit} (${limits.POLYNOMIAL_TERMS_VARIABLE}, default "
        f"{limits.MAX_POLYNOMIAL_TERMS})"
    )


def monomial_terms(poly, state: frozenset, denominator: int = 1) -> list:
    """A ring polynomial's terms grouped by their state part: ``[(the state monomial's factors,
    its coefficient (parameters))]``, the monomials not multiplied out, each number divided by
    ``denominator``. Many monomials share a coefficient, and every one a few powers: each
    distinct one is built once."""
    terms, coefficients = _classified_terms(poly, state, denominator, _as_they_are)
    return [(factors, coefficients[k]) for factors, k, _ in terms]


def proportional_terms(poly, state: frozenset, denominator: int = 1) -> tuple[list, list]:
    """``(terms, coefficients)``: :func:`monomial_terms` with the coefficients that are equal up
    to a rational factor built once, ``terms`` as ``[(the state monomial's factors, k, ratio)]``
    for the coefficient ``ratio * coefficients[k]`` (``ratio`` a SymPy rational). Over the
    integers (``ZZ``), where that factor is the ratio of the two coefficients' contents (the gcd
    of the numbers, with the sign of the number of the largest exponents), found on the numbers;
    over any other domain only equal coefficients are one (``ratio`` 1)."""
    classify = _up_to_content if poly.ring.domain == ZZ else _as_they_are
    return _classified_terms(poly, state, denominator, classify)


def _as_they_are(terms: list) -> tuple:
    return frozenset(terms), 1


def _up_to_content(terms: list) -> tuple:
    """``(key, content)`` of integer ``[(exponents, number)]``: the numbers divided by their gcd
    signed as the number of the largest exponents, the same key for proportional terms."""
    content = math.gcd(*(number for _, number in terms))
    if max(terms)[1] < 0:
        content = -content
    return frozenset((exponents, number // content) for exponents, number in terms), content


def _classified_terms(poly, state: frozenset, denominator: int, classify) -> tuple[list, list]:
    """``(terms, coefficients)`` of :func:`proportional_terms`, the classes of the coefficients'
    ``[(exponents, number)]`` given by ``classify`` (``(key, scale)``: equal keys, coefficients
    proportional as their scales)."""
    gens = poly.ring.symbols
    to_sympy = poly.ring.domain.to_sympy
    on_state = [i for i, g in enumerate(gens) if depends_on(g, state)]
    on_parameters = [i for i, g in enumerate(gens) if not depends_on(g, state)]
    state_part, parameter_part = _picker(on_state), _picker(on_parameters)
    parts: dict = {}  # exponents of the state generators -> the parameter terms
    for exponents, number in poly.items():  # unsorted: what is built of them is canonical
        parts.setdefault(state_part(exponents), []).append((parameter_part(exponents), number))
    powers = _Powers(gens)  # (generator, exponent) -> its power
    classes: dict = {}  # a class's key -> (its index, the scale of its first coefficient)
    coefficients: list = []  # of the classes, each its first coefficient
    ratios: dict = {}  # (scale, first scale) -> their ratio: a few distinct ones

    def coefficient(terms) -> sp.Expr:
        return sp.Add(
            *[
                sp.Mul(
                    to_sympy(number) / denominator if denominator != 1 else to_sympy(number),
                    *[powers[i, e] for i, e in zip(on_parameters, exponents) if e],
                )
                for exponents, number in terms
            ]
        )

    def classified(terms) -> tuple:
        key, scale = classify(terms)
        if key not in classes:
            classes[key] = len(coefficients), scale
            coefficients.append(coefficient(terms))
        k, first = classes[key]
        if (scale, first) not in ratios:
            ratios[scale, first] = sp.Rational(int(scale), int(first))
        return k, ratios[scale, first]

    terms = [
        (tuple([powers[i, e] for i, e in zip(on_state, key) if e]), *classified(terms))
        for key, terms in parts.items()
    ]
    return terms, coefficients


class _Powers(dict):
    """``powers[i, e]``: ``gens[i] ** e``, each built once (a lookup in C, Python only when new)."""

    def __init__(self, gens):
        super().__init__()
        self._gens = gens

    def __missing__(self, key):
        i, e = key
        self[key] = power = self._gens[i] ** e
        return power


def _picker(indices: list):
    """``lambda t: tuple(t[i] for i in indices)``, in C (``operator.itemgetter``)."""
    if len(indices) == 1:
        return lambda t, i=indices[0]: (t[i],)
    return operator.itemgetter(*indices) if indices else lambda t: ()


def collect_monomials(expr: sp.Expr, state: frozenset, polynomial=None) -> sp.Expr:
    """An expanded expression as ``sum(coefficient(params) * monomial(state))``; ``polynomial``:
    ``expr`` in a ring over its leaves (and maybe others) if known, else it is expanded."""
    if polynomial is None:
        polynomial = ring_polynomial(expr, leaves(expr))
    return monomial_sum(monomial_terms(polynomial, state))


def monomial_sum(terms) -> sp.Expr:
    """The sum of :func:`monomial_terms`' ``(factors, coefficient)``, each term one product
    (:func:`_canonical_product`, with the ranks of all their factors in SymPy's order), the
    terms sorted by :func:`terms_order`."""
    terms = [(factors, c) for factors, c in terms if c != 0]
    factors = {f for fs, c in terms for f in (*fs, *(c.args if c.is_Mul else (c,)))}
    order = sorted((f for f in factors if not f.is_Number), key=_ARGS_ORDER)
    rank = {f: i for i, f in enumerate(order)}
    products = [_canonical_product(c, fs, rank) for fs, c in terms]
    return assembled(sp.Add, products, terms_order(products))


def terms_order(terms: list):
    """A key that sorts ``terms`` as ``Add`` sorts its arguments (``Basic.compare``: by class,
    then a product by its number of factors and its factors one by one, anything else as a
    whole), made of integers: the ranks, in that order, of the classes, of the products'
    factors and of the other terms, each distinct one sorted once. Sorting the terms themselves
    compares their factors' trees at every comparison: 7.3 of a 7-joint arm's 43.6 s of
    Christoffel symbols went to that sort (under the profiler, 2026-12-24)."""
    elements = {a for t in terms for a in (t.args if t.is_Mul else (t,))}
    rank = {e: i for i, e in enumerate(sorted(elements, key=_ARGS_ORDER))}
    by_class = {type(t): t for t in terms}
    place = {type(t): i for i, t in enumerate(sorted(by_class.values(), key=_ARGS_ORDER))}

    def key(term) -> tuple:
        if term.is_Mul:
            return place[sp.Mul], len(term.args), tuple(map(rank.__getitem__, term.args))
        return place[type(term)], 0, (rank[term],)

    return key


def _canonical_product(coefficient: sp.Expr, factors: tuple, rank: dict) -> sp.Expr:
    """``sp.Mul(coefficient, *factors)`` for a monomial's parameter coefficient and its distinct
    state powers (:func:`assembled`, sorted by ``rank``: the order of all the factors of one
    sum, found once for the sum)."""
    args = [*(coefficient.args if coefficient.is_Mul else (coefficient,)), *factors]
    return assembled(sp.Mul, args, rank.__getitem__)


def factored_sum(terms, shareable=None) -> sp.Expr:
    """The sum of ``terms`` (products) with the factors they share pulled out, greedily:
    ``a*x + a*y + b*z -> a*(x + y) + b*z``, one product saved per term moved in but one. While a
    factor (one for which ``shareable`` holds, any if it is None; a power counts as a factor of
    its own) is in several products with two or more factors that are not numbers, the one in
    most (ties: the first in SymPy's order) is pulled out of every term that has it, and their
    rest is factored in turn. Exact; of a polynomial, a multivariate Horner form. One sum is
    built at the end (building it level by level is quadratic in the terms)."""
    monomials = []
    for t in terms:
        number, factors = t.as_coeff_mul()
        monomials.append((t, number, frozenset(factors)))
    return _factored(monomials, shareable)


def factored_products(products, shareable=None) -> sp.Expr:
    """:func:`factored_sum` of the products ``(number, (non-number factors))``, not multiplied
    out first."""
    return _factored([(None, n, frozenset(factors)) for n, factors in products], shareable)


def _factored(monomials, shareable) -> sp.Expr:
    """:func:`factored_sum` of ``(term or None, number, its other factors as a set)`` (a
    product's factors are distinct). The factors are numbered first, so that the sets and
    counts of the greedy search are of Python's integers (hashed in C: ``Basic.__hash__`` is a
    Python call, 3.3 million of them here for a 7-joint arm), and whether each is ``shareable``
    and its place in SymPy's order are asked once."""
    numbers: dict = {}  # a factor -> its number, in the order met
    numbered = [
        (t, n, frozenset([numbers.setdefault(f, len(numbers)) for f in fs]))
        for t, n, fs in monomials
    ]
    factors = list(numbers)  # its number -> the factor
    allowed = None if shareable is None else [shareable(f) for f in factors]
    order = functools.cache(lambda k: sp.default_sort_key(factors[k]))
    return _pulled(numbered, factors, allowed, order)


def _pulled(monomials, factors: list, allowed, order) -> sp.Expr:
    """:func:`_factored` on numbered factors: ``factors[k]`` is factor k, ``allowed[k]`` whether
    it may be pulled out (None: all), ``order(k)`` its sort key. The sums and products are built
    as their constructors would build them (:func:`assembled`): through the constructors,
    ``factored_products`` took 12.4-14.0 s of CPU for icub_arm's 2614 regressor columns,
    5.1-8.1 s this way (three runs each, alternating; so101's 1079: 1.2-1.3 s both ways), the
    same trees (2026-12-25)."""

    def eligible(numbers):
        if len(numbers) < 2:
            return ()
        return numbers if allowed is None else [k for k in numbers if allowed[k]]

    lists = [eligible(numbers) for _, _, numbers in monomials]
    counts = Counter(itertools.chain.from_iterable(lists))
    pieces = []
    while monomials:
        most = max((c for c in counts.values() if c >= 2), default=0)
        if not most:
            break
        factor = min((k for k, c in counts.items() if c == most), key=order)
        inside, outside, rest = [], [], []
        for monomial, numbers in zip(monomials, lists):
            _, number, all_numbers = monomial
            if factor in all_numbers:  # also a term it does not count in: -x gives -1
                inside.append((None, number, all_numbers - {factor}))
                for k in numbers:  # Counter.subtract, without its Python-level dispatch
                    counts[k] -= 1
            else:
                outside.append(monomial)
                rest.append(numbers)
        inner = _pulled(inside, factors, allowed, order)
        pieces.append(assembled(sp.Mul, (factors[factor], *sp.Mul.make_args(inner))))
        monomials, lists = outside, rest
    leaves = [
        term if term is not None else assembled(sp.Mul, (number, *[factors[k] for k in numbers]))
        for term, number, numbers in monomials
    ]
    return assembled(sp.Add, pieces + leaves)


def pull_common_factors(expr: sp.Expr) -> sp.Expr:
    """``a*x*y + b*x*z -> x*(a*y + b*z)``: factors shared by every term of a sum, pulled out."""
    terms = sp.Add.make_args(expr)
    if len(terms) < 2:
        return expr
    common = Counter(sp.Mul.make_args(terms[0]))
    for term in terms[1:]:
        common &= Counter(sp.Mul.make_args(term))
    common = {f: k for f, k in common.items() if not f.is_Number}
    if not common:
        return expr
    shared = sp.Mul(*[f**k for f, k in common.items()])
    return shared * sp.Add(*[_divide_factors(t, common) for t in terms])


def _divide_factors(term: sp.Expr, common: dict) -> sp.Expr:
    remaining = Counter(sp.Mul.make_args(term))
    remaining.subtract(common)
    return sp.Mul(*[f**k for f, k in remaining.items() if k])


def pythagorean_monomials(expr: sp.Expr, state: frozenset) -> sp.Expr:
    """``expr`` expanded, with ``sin(a)**2 = 1 - cos(a)**2`` applied until no sine is left at an
    even power (exact; such pairs cancel), as ``sum(coefficient(params) * monomial(state))``.
    Formed in a sparse polynomial ring (:func:`reduce_sines`), not on the expression tree:
    expanding the tree, rewriting and expanding again took 23.7 of a 6-joint arm's 32.7 s of Mbar
    (CPU under the profiler; 8.2 s in all after). ``tests/conftest.py`` keeps the tree route as
    the reference."""
    return monomial_sum(monomial_terms(pythagorean_polynomial(expr), state))


def pythagorean_polynomial(expr: sp.Expr):
    """``expr`` (a polynomial in sines, cosines and other leaves) in a ring over the sine and the
    cosine of each of its angles, then its other leaves, with at most one power of each sine per
    term (:func:`reduce_sines`)."""
    return pythagorean_polynomials([expr])[0][0]


def pythagorean_polynomials(exprs, extra=(), workers: int = 1) -> tuple[list, int]:
    """``(polynomials, k)``: :func:`pythagorean_polynomial` of each of ``exprs``, all in one ring:
    the sines of the k angles of all of them, their cosines (both sorted), then the other leaves
    and ``extra`` (sorted). An expression's generators are in the order of its own ring's, so its
    terms are too. Each distinct expression is converted once, on its own (no subtree is shared
    between two conversions), in ``workers`` processes (:func:`amgen.parallel.forked_map`; the
    same polynomials, their terms in the same order). Equal expressions are common: a symmetric
    matrix's entries (so101's regressor converts 98 nonzero entries of Mbar, gbar and T_dot, 56
    of them distinct)."""
    angles = sorted({f.args[0] for f in trigonometric_atoms(exprs)}, key=sp.default_sort_key)
    pairs = [sp.sin(a) for a in angles] + [sp.cos(a) for a in angles]
    others = set(extra).union(*(leaves(e) for e in exprs)) - set(pairs)
    gens = pairs + sorted(others, key=sp.default_sort_key)
    floats = any(e.has(sp.Float) for e in exprs)  # one ring for all
    ring = _ring(tuple(gens), EXRAW if floats else QQ)

    distinct = {e: i for i, e in enumerate(dict.fromkeys(exprs))}  # in the order met
    originals = list(distinct)

    def terms_of(i: int) -> dict:  # a ring element would travel with a ring of its own
        return dict(reduce_sines(ring_polynomial(originals[i], gens, floats), len(angles)))

    terms, _ = forked_map(terms_of, range(len(originals)), workers)
    return [ring_element(ring, terms[distinct[e]]) for e in exprs], len(angles)


def reduce_sines(poly, k: int):
    """``sin^(2h + r) = (1 - cos^2)^h sin^r`` for each angle (generator i its sine, k + i its
    cosine), term by term: the remainder of the division by the ``sin^2 + cos^2 - 1``. A term
    without an even power of a sine stays as it is; the others' expansions are formed once per
    combination of powers (a regressor row has ~10^5 terms and a few dozen combinations). The
    exponents are read with slices and ``map`` (in C), not a generator per term: g1_arm's mass
    matrix 9.8 -> 7.0 s of CPU in this function, icub_arm's 1.5 -> 1.1 s (both versions on the
    same polynomials in one process, the same terms in the same order; 2026-12-25)."""
    ring = poly.ring
    zero = ring.domain.zero
    reduced: dict = {}
    expansions: dict = {}  # halves -> [(exponent added to each cosine, weight)]
    for exponents, number in poly.items():
        sines = exponents[:k]
        if max(sines, default=0) < 2:  # no even power of a sine (in C: most terms)
            reduced[exponents] = reduced[exponents] + number if exponents in reduced else number
            continue
        halves = tuple([e >> 1 for e in sines])
        expansion = expansions.get(halves)
        if expansion is None:
            expansion = expansions[halves] = _sine_expansion(halves, ring.domain)
        odd, cosines, rest = tuple([e & 1 for e in sines]), exponents[k : 2 * k], exponents[2 * k :]
        for raised, weight in expansion:
            key = odd + tuple(map(operator.add, cosines, raised)) + rest
            reduced[key] = reduced.get(key, zero) + number * weight
    return ring_element(ring, reduced)


def _sine_expansion(halves: tuple, domain) -> list:
    """``prod_i (1 - c_i^2)^h_i = sum_t prod_i C(h_i, t_i) (-1)^t_i c_i^(2 t_i)`` as
    ``[((2 t_i for each i), the weight in ``domain``)]``."""
    terms = []
    for choice in itertools.product(*[range(h + 1) for h in halves]):
        weight = math.prod((-1) ** t * math.comb(h, t) for h, t in zip(halves, choice))
        terms.append((tuple(2 * t for t in choice), domain.convert(weight)))
    return terms


def ring_element(ring, terms: dict):
    """The element of ``ring`` with these ``{exponents: coefficient}`` terms, the zero ones
    dropped: ``ring.from_dict`` for coefficients in the ring's domain already (the sums and
    products of its own), without its conversion of each one (1.7 of the 39 million Python calls
    of so101's regressor, 2026-12-24)."""
    return ring.zero.new({e: c for e, c in terms.items() if c})


def over_the_integers(polys) -> tuple[list, int]:
    """``(polys times d, d)``: polynomials of one ring over the rationals as polynomials over the
    integers, ``d`` the least common denominator of all their coefficients. Sums, products and
    derivatives of Python's integers are C arithmetic; those of SymPy's rationals are Python's,
    a gcd each (a fifth of the Python calls of so101's regressor, 2026-12-24). Over any other
    domain (floating-point coefficients) they stay as they are, ``d`` 1."""
    ring = polys[0].ring
    if ring.domain != QQ:
        return list(polys), 1
    d = math.lcm(*(c.denominator for poly in polys for c in poly.values()))
    integers = _ring(ring.symbols, ZZ)
    integer = integers.domain.dtype
    return [
        ring_element(
            integers, {e: integer(c.numerator * (d // c.denominator)) for e, c in poly.items()}
        )
        for poly in polys
    ], d


def ring_partials(ring, x: sp.Symbol) -> dict:
    """``{i: (j, number)}``: ``d gens[i] / d x = number * gens[j]`` (j None: a number) for every
    generator of ``ring`` that depends on ``x`` (a sine or cosine of ``x``, ``x`` itself)."""
    index = {g: j for j, g in enumerate(ring.symbols)}
    partials = {}
    for i, generator in enumerate(ring.symbols):
        if x not in generator.free_symbols:
            continue
        number, rest = derivative(generator, x).as_coeff_Mul()
        if rest != 1 and rest not in index:
            raise ValueError(f"d {generator} / d {x} = {number * rest}: not in the ring")
        partials[i] = (None if rest == 1 else index[rest], ring.domain.convert(number))
    return partials


def ring_derivative(poly, partials: dict, sines: int = 0):
    """``d poly / d x`` term by term (the product rule on each monomial), from the partials of
    the generators (:func:`ring_partials`). ``sines``: the ring's first ``sines`` generators
    are sines whose cosines follow (as :func:`pythagorean_polynomial` orders them) and
    ``poly`` has at most one power of each sine per term; so has the derivative then
    (``sin^2 = 1 - cos^2`` where a cosine's derivative meets its sine), the same as
    :func:`reduce_sines` of it."""
    if not partials:
        return poly.ring.zero
    return ring_element(poly.ring, added_derivative({}, poly, partials, sines))


def added_derivative(terms: dict, poly, partials: dict, sines: int = 0, times=None) -> dict:
    """``terms`` (``{exponents: coefficient}``, changed in place and returned) plus the terms of
    :func:`ring_derivative` ``(poly, partials, sines)``, each times the generator of index
    ``times`` if given (one that does not depend on ``x``: its exponent raised by one). A sum of
    derivatives times velocities, ``sum_j mu_j dp/dq_j``, is formed in one dictionary this way,
    without a polynomial for each derivative and another pass to multiply it."""
    zero = poly.ring.domain.zero

    def add(monomial, value):
        key = tuple(monomial)
        terms[key] = terms.get(key, zero) + value

    for exponents, number in poly.items():
        base = exponents
        if times is not None:
            base = list(exponents)
            base[times] += 1
        for i, (j, factor) in partials.items():
            power = exponents[i]
            if not power:
                continue
            monomial = list(base)
            monomial[i] -= 1
            value = number * factor * power
            if j is None:
                add(monomial, value)
                continue
            monomial[j] += 1
            if j < sines and monomial[j] == 2:  # s^2 c^e = c^e - c^(e + 2)
                monomial[j] = 0
                add(monomial, value)
                monomial[sines + j] += 2
                add(monomial, -value)
            else:
                add(monomial, value)
    return terms


def at_zero_angle(poly, angle: sp.Expr):
    """``poly`` at ``angle = 0``: its sine 0 and its cosine 1 (terms with the sine dropped, the
    cosine's power removed); as it is if ``angle``'s sine and cosine are not generators."""
    gens = poly.ring.symbols
    if sp.sin(angle) not in gens:
        return poly
    s, c = gens.index(sp.sin(angle)), gens.index(sp.cos(angle))
    result: dict = {}
    for exponents, number in poly.items():
        if exponents[s]:
            continue
        key = exponents[:c] + (0,) + exponents[c + 1 :]
        result[key] = result[key] + number if key in result else number
    return ring_element(poly.ring, result)


def rate_at_zero_angle(poly, angle: sp.Expr):
    """``d poly / d angle`` at ``angle = 0``, for ``poly`` with at most one power of
    ``sin(angle)`` per term (the canonical form of :func:`pythagorean_polynomial`): there the
    derivative of ``sin(angle) cos(angle)^m r`` is ``r`` and that of ``cos(angle)^m r`` is 0, so
    it is the terms with the sine, without it and without the cosine's power; no derivative is
    formed. Zero if ``angle``'s sine is not a generator."""
    gens = poly.ring.symbols
    if sp.sin(angle) not in gens:
        return poly.ring.zero
    s = gens.index(sp.sin(angle))
    low, high = sorted((s, gens.index(sp.cos(angle))))
    result: dict = {}
    for exponents, number in poly.items():
        if exponents[s] > 1:
            raise ValueError(f"{sp.sin(angle)}**{exponents[s]} in a term: not the canonical form")
        if exponents[s]:
            key = exponents[:low] + (0,) + exponents[low + 1 : high] + (0,) + exponents[high + 1 :]
            result[key] = result[key] + number if key in result else number
    return ring_element(poly.ring, result)


def cost_model(state: frozenset) -> tuple:
    """``(depends on the state, cost on the state, cost in all)`` for :func:`cheapest`, each
    remembering its subexpressions (:func:`dependence`, :func:`state_costs`): expressions
    formed from the same trees (the Christoffel symbols of one mass matrix) cost their shared
    subtrees once when they share one model."""
    on_state = dependence(state)
    return on_state, state_costs(on_state), state_costs(dependence(None))


def cheapest(
    expr: sp.Expr,
    state: frozenset,
    pythagorean: bool = False,
    costs: tuple | None = None,
    polynomial=None,
) -> sp.Expr:
    """The cheapest of: the expression as built, its collected expansion (also with the factors
    common to all terms pulled out) and, if asked, its Pythagorean reduction. Ties in state
    cost go to the form with fewer operations in all (parameters included), then to the
    canonical collected form, which gives the CSE pass the most to share. ``costs``: a
    :func:`cost_model` of ``state`` shared between calls (a new one by default);
    ``polynomial``: as :func:`collect_monomials` takes it."""
    on_state, cost, total = costs or cost_model(state)
    if not on_state(expr):
        return expr
    collected = collect_monomials(expr, state, polynomial)
    candidates = [collected, pull_common_factors(collected), expr]
    if pythagorean:
        candidates.append(pythagorean_monomials(expr, state))
    # the candidates share subtrees: each costs once; the cost in all only decides a tie
    costs = [cost(e) for e in candidates]
    least = min(costs)
    tied = [e for e, c in zip(candidates, costs) if c == least]
    return tied[0] if len(tied) == 1 else min(tied, key=total)
