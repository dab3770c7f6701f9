"""Structure-aware simplification: cheap rewrites chosen by their cost at run time.

Subexpressions that depend only on parameters are computed once per parameter set (the generated
"prepared parameters"), so the cost that matters is the number of operations on the *state*
(q, mu, q_dot). Each rewrite below is exact; :func:`cheapest` keeps the form with the lowest
state cost. No blanket ``simplify``: it is slow and its result depends on heuristics.
"""

from __future__ import annotations

import sympy as sp


def depends_on(expr: sp.Expr, state: frozenset) -> bool:
    return not expr.free_symbols.isdisjoint(state)


def state_cost(expr: sp.Expr, state: frozenset) -> int:
    """Operations on the state, counting parameter-only subexpressions as free (prepared)."""
    if not depends_on(expr, state) or expr.is_Symbol:
        return 0
    if expr.is_Add or expr.is_Mul:
        varying = [a for a in expr.args if depends_on(a, state)]
        glue = len(varying) - 1 + (len(varying) < len(expr.args))
        return glue + sum(state_cost(a, state) for a in varying)
    if expr.is_Pow and expr.exp.is_Integer:
        exponent = int(expr.exp)
        return abs(exponent) - 1 + (exponent < 0) + state_cost(expr.base, state)
    return 1 + sum(state_cost(a, state) for a in expr.args)


def split_coefficient(term: sp.Expr, state: frozenset) -> tuple[sp.Expr, sp.Expr]:
    """``term = coefficient * monomial`` with a parameter-only coefficient."""
    factors = sp.Mul.make_args(term)
    coefficient = sp.Mul(*[f for f in factors if not depends_on(f, state)])
    monomial = sp.Mul(*[f for f in factors if depends_on(f, state)])
    return coefficient, monomial


def collect_monomials(expr: sp.Expr, state: frozenset) -> sp.Expr:
    """An expanded expression as ``sum(coefficient(params) * monomial(state))``."""
    terms: dict = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        coefficient, monomial = split_coefficient(term, state)
        terms[monomial] = terms.get(monomial, 0) + coefficient
    return sp.Add(*[sp.factor_terms(c) * m for m, c in terms.items() if c != 0])


def reduce_pythagorean(expr: sp.Expr) -> sp.Expr:
    """Expand and replace ``sin(a)**2`` by ``1 - cos(a)**2`` (exact), so that such pairs cancel."""
    expanded = sp.expand(expr)

    def is_even_sine_power(e):
        return e.is_Pow and isinstance(e.base, sp.sin) and e.exp.is_Integer and e.exp >= 2

    def rewrite(e):
        half, rest = divmod(int(e.exp), 2)
        return (1 - sp.cos(e.base.args[0]) ** 2) ** half * e.base ** rest

    return sp.expand(expanded.replace(is_even_sine_power, rewrite))


def cheapest(expr: sp.Expr, state: frozenset) -> sp.Expr:
    """The cheapest of: the expression as built, its collected expansion (each also with common
    factors pulled out) and its Pythagorean reduction."""
    if not depends_on(expr, state):
        return sp.factor_terms(expr)
    collected = collect_monomials(expr, state)
    candidates = [expr, sp.factor_terms(expr), collected, sp.factor_terms(collected),
                  collect_monomials(reduce_pythagorean(expr), state)]
    return min(candidates, key=lambda e: (state_cost(e, state), sp.count_ops(e)))


def cheapest_matrix(m: sp.Matrix, state: frozenset) -> sp.Matrix:
    return m.applyfunc(lambda e: cheapest(e, state))
