"""The orders in which SymPy sorts a sum's terms, computed the short way for generated code.

SymPy's key for a sum's terms (``as_ordered_terms``: the order its printers write a sum in, and
part of the sort key that decides which of ``e`` and ``-e`` is written with the minus) is the
terms' exponents over their bases, then their coefficients, which it evaluates to ``complex``
with ``evalf`` for each term. :func:`ordered_terms` uses the exponents alone where they decide,
:func:`minus_leads` the sign of the first term, :func:`sort_key` both for the sums inside a key.
"""

from __future__ import annotations

import functools

import sympy as sp


def ordered_terms(expr: sp.Add) -> list:
    """``expr.as_ordered_terms()``, the order in which SymPy's printers write a sum, in a fraction
    of its time for the sums of generated code (:func:`_by_exponents`); other sums go to SymPy."""
    args = expr.args
    # SymPy returns ``Number + Number*x`` (the first positive, the second negative) as it is
    if len(args) == 2:
        number, other = sorted(args, key=lambda a: not isinstance(a, (sp.Number, sp.NumberSymbol)))
        if isinstance(number, (sp.Number, sp.NumberSymbol)) and isinstance(other, sp.Mul):
            factors = sorted(other.args, key=lambda a: not isinstance(a, sp.Number))
            if (
                len(factors) == 2
                and isinstance(factors[0], sp.Number)
                and number.is_positive
                and factors[0].is_negative
            ):
                return [number, other]
    terms = _by_exponents(expr)
    return expr.as_ordered_terms() if terms is None else terms


def _by_exponents(expr: sp.Add) -> list | None:
    """The terms of ``expr`` in SymPy's order where each is a number times integer powers of
    non-numbers (symbols, sums, calls), else None. SymPy's key is the terms' exponents over those
    bases (in ``default_sort_key`` order), decreasing lexicographically, then the coefficient.
    Two such terms of a canonical sum never have the same exponents (they would have been
    collected), so the coefficient never decides."""
    terms, bases = [], set()
    for term in expr.args:
        powers = {}
        rest = term.as_coeff_Mul()[1]
        for factor in sp.Mul.make_args(rest) if rest is not sp.S.One else ():
            base, exponent = factor.as_base_exp()
            if factor.is_number or not exponent.is_Integer:
                return None
            powers[base] = int(exponent)
        bases.update(powers)
        terms.append((term, powers))
    order = sorted(bases, key=sort_key)
    return [term for term, _ in sorted(terms, key=lambda t: [-t[1].get(b, 0) for b in order])]


def minus_leads(expr: sp.Add) -> bool | None:
    """Whether ``expr``'s sort key is below that of ``-expr`` (SymPy's choice between ``expr``
    and ``-expr`` when both have as many terms with a minus, ``Add.could_extract_minus_sign``),
    or None where SymPy must be asked. The two sums have the same terms up to their signs, in
    the same order (:func:`_by_exponents`), so the first term decides, and its key differs from
    its negation's in the coefficient alone: the key is below when the first term's coefficient
    is negative. Not for two terms with a number among them (:func:`ordered_terms` keeps those
    as they are); of more, the number comes last."""
    if len(expr.args) == 2 and any(a.is_Number for a in expr.args):
        return None
    terms = _by_exponents(expr)
    return None if terms is None else bool(terms[0].as_coeff_Mul()[0].is_extended_negative)


@functools.lru_cache(maxsize=100_000)  # SymPy's cache size; factors and bases repeat
def sort_key(expr):
    """``default_sort_key(expr)``, SymPy's order of a product's factors and of a sum's bases,
    with the sums inside ``expr`` ordered by :func:`ordered_terms` (``Expr.sort_key`` orders them
    by ``as_ordered_terms``). Classes with their own ``sort_key`` (numbers, symbols) keep it."""
    if not isinstance(expr, sp.Expr) or type(expr).sort_key is not sp.Expr.sort_key:
        return sp.default_sort_key(expr)
    coefficient, rest = expr.as_coeff_Mul()
    exponent = sp.S.One
    if rest.is_Pow:
        rest, exponent = rest.as_base_exp()
        if rest is sp.E:
            return expr.sort_key()  # SymPy keys E**x as exp(x)
    if rest.is_Dummy:
        args = (rest.sort_key(),)
    elif rest.is_Atom:
        args = (str(rest),)
    elif not rest.is_commutative:
        return expr.sort_key()  # the order of non-commuting factors is theirs
    else:
        parts = ordered_terms(rest) if rest.is_Add else rest.args
        args = tuple(sort_key(a) for a in (sorted(parts, key=sort_key) if rest.is_Mul else parts))
    return rest.class_key(), (len(args), args), exponent.sort_key(), coefficient
