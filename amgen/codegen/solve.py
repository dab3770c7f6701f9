"""A linear solve ``A x = b`` unrolled into straight-line code: the sparse LDL^T factorization of
a symmetric positive definite A whose structural zeros are known (eq. 49 solved for mu_dot).

As Pinocchio's ABA exploits the kinematic tree, this exploits the structure of the derived
matrix: only its structural nonzeros are ever touched, and a pivot or a multiplier that depends
on the parameters only is a prepared constant (a constant diagonal entry costs no division at run
time).

Right-looking elimination; for each eliminated index k, with ``u_i = a_ik`` its remaining
neighbours::

    r_k = 1 / a_kk,  l_ik = u_i r_k,  a_ij -= l_ik u_j,  b_i -= l_ik b_k   (forward: L y = b)
    x_k = b_k r_k - sum_i l_ik x_i                                        (backward, reverse order)

Straight-line code runs as fast as its critical path allows, and here that path is the chain of
dependent divisions: a pivot's reciprocal waits for the Schur updates of every earlier pivot
that touches it. The order is therefore chosen by blocks (:func:`next_block`): one index, or two
coupled ones p, q whose second pivot comes from the determinant of their 2x2 block,

    d_q = a_qq - a_pq^2 / a_pp = det / a_pp,  det = a_pp a_qq - a_pq^2,  r_q = a_pp (1 / det),

so that ``1 / det`` and ``1 / a_pp`` are computed side by side, one division deep for both pivots;
blocks that share no neighbour do not wait for each other at all. For the bundled robots this
takes the chain of dependent divisions from up to six (point pivots in minimum fill-in order) to
two or three.

Stability. No pivoting: A is symmetric positive definite, so every pivot ``d_k`` of LDL^T is
positive, at least A's smallest eigenvalue (it is a Schur complement of A), and the factorization
is backward stable without row exchanges. The determinant form only changes how ``d_q`` is
evaluated, not the factorization: ``det`` is a 2x2 leading minor of the current Schur complement
(positive), and its rounding error relative to ``det``, a few eps (a_pp a_qq + a_pq^2) / det, is
the point form's bound for ``a_qq - a_pq^2 / a_pp`` relative to ``d_q``, a few eps (a_qq + a_pq^2
/ a_pp) / d_q (numerator and denominator times a_pp), so ``r_q`` is as accurate as the point
form's ``1 / d_q`` (tests/test_forward_dynamics.py checks the solve against LAPACK at the edges
of the domain, against the bound of a backward stable solve).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import sympy as sp


def next_block(edges: dict, left: set, constant: Callable, level: dict) -> tuple[int, ...]:
    """The block to eliminate next among the indices ``left``: one index, or two coupled ones.
    By (fill-in it adds, its division depth, divisions per index, indices). ``edges[i]``: i's
    structural neighbours (fill included); ``constant(block)``: whether the block's entries are
    prepared constants (its reciprocals are, too); ``level[i]``: the division depth of i's
    current entries."""
    pairs = [(k, j) for k in left for j in edges[k] & left if k < j]

    def key(block):
        nb = sorted(set().union(*(edges[k] for k in block)) & left - set(block))
        fill = sum(1 for a in nb for b in nb if a < b and b not in edges[a])
        divisions = 0 if constant(block) else 1
        return fill, block_level(block, constant, level), divisions / len(block), sorted(block)

    return min([(k,) for k in left] + pairs, key=key)


def block_level(block, constant: Callable, level: dict) -> int:
    """The division depth of a block's pivots: its entries' depth, plus one unless prepared."""
    return max(level[k] for k in block) + (0 if constant(block) else 1)


def ldl_solve(
    A: dict, b: list, fold: Callable[[sp.Expr], sp.Expr]
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Symbol]]:
    """Straight-line code for ``x = A^-1 b``.

    ``A``: the nonzero entries ``{(i, j): expression}`` of the lower triangle (i >= j), including
    the diagonal; ``b``: n expressions. ``fold(e)`` turns an expression of prepared constants
    into one prepared constant (and returns any other expression unchanged). Returns
    ``(assignments, x)``: ``(symbol, expression)`` in evaluation order (symbols ``_ldl<i>`` for
    the caller to rename) and the symbols holding x."""
    n = len(b)
    a = {}  # current entries, both orders, as atoms
    code: list[tuple[sp.Symbol, sp.Expr]] = []
    named: dict[sp.Expr, sp.Symbol] = {}  # equal entries (x and y often couple alike): once

    def atom(e):
        e = fold(common_factors_pulled(e))
        if e.is_Atom:
            return e
        if e not in named:  # named by position, not Dummies: they sort by creation count
            named[e] = sp.Symbol(f"_ldl{len(code)}", real=True)
            code.append((named[e], e))
        return named[e]

    for (i, j), e in A.items():
        a[i, j] = a[j, i] = atom(e)
    y = [atom(e) for e in b]
    edges = {i: {j for j in range(n) if j != i and (i, j) in a} for i in range(n)}
    left, level = set(range(n)), dict.fromkeys(range(n), 0)
    order, reciprocals, multipliers = [], {}, {}

    def constant(block):
        return all(_is_prepared(a[i, j]) for i in block for j in block if (i, j) in a)

    while left:
        block = next_block(edges, left, constant, level)
        depth = block_level(block, constant, level)
        left -= set(block)
        neighbours = sorted(set().union(*(edges[k] for k in block)) & left)
        for s, (k, r) in enumerate(zip(block, _reciprocals(block, a, atom))):
            rows = [i for i in [*block[s + 1 :], *neighbours] if (i, k) in a]
            skip = {(block[1], block[1])} if s < len(block) - 1 else set()
            _eliminate(k, r, rows, skip, a, y, multipliers, atom)
            order.append(k)
            reciprocals[k] = r
        for i in neighbours:
            edges[i] |= set(neighbours) - {i}
            level[i] = max(level[i], depth)
    x: dict[int, sp.Expr] = {}
    for k in reversed(order):
        later = [i for (i, kk) in multipliers if kk == k]
        x[k] = atom(y[k] * reciprocals[k] - sp.Add(*[multipliers[i, k] * x[i] for i in later]))
    return code, [x[k] for k in range(n)]


def common_factors_pulled(e: sp.Expr) -> sp.Expr:
    """``sp.factor_terms(e)`` for a sum ``e`` (its common factors, common sign and common
    denominator pulled out), anything else as it is. The entries here, sums of the function's
    temporaries after its CSE, seldom have any (one entry of all the robots measured, a common
    sign in the ``yx`` 4-joint chain arm), and ``factor_terms`` took about a millisecond for
    each, 3.6% of ``amgen generate``'s CPU: a sum that provably has none is returned as it is
    (:func:`_nothing_in_common`). The sums that still went to ``factor_terms`` were those with
    the factored sums of the CSE in their terms (``t3*(t5 + t7)``), and all came back unchanged:
    such a sum is decided here too (the ``yx`` 7-joint arm: 16 sums, 1.9 s of the main process
    under the profiler, 0.24 million Python calls)."""
    if not e.is_Add or _nothing_in_common(e.args):
        return e
    return sp.factor_terms(e)


def _nothing_in_common(terms) -> bool:
    """Whether ``factor_terms`` leaves a sum of these terms as it is: each an integer times
    symbols and sums at positive integer powers (no denominator, no function for it to factor),
    each of those sums with nothing in common itself (``factor_terms`` works inside them too),
    the integers coprime and not all negative, no symbol or sum in every term."""
    coefficients, shared = [], None
    for term in terms:
        coefficient, rest = term.as_coeff_Mul()
        if not coefficient.is_Integer:
            return False
        bases = set()
        for factor in sp.Mul.make_args(rest) if rest is not sp.S.One else ():
            base, exponent = factor.as_base_exp()
            if not (exponent.is_Integer and exponent > 0 and _left_as_it_is(base)):
                return False
            bases.add(base)
        coefficients.append(int(coefficient))
        shared = bases if shared is None else shared & bases
    return not shared and math.gcd(*coefficients) == 1 and any(c > 0 for c in coefficients)


def _left_as_it_is(base) -> bool:
    return base.is_Symbol or (base.is_Add and _nothing_in_common(base.args))


def _reciprocals(block, a: dict, atom) -> list[sp.Expr]:
    """The block's pivot reciprocals: ``1 / a_pp`` and, for a pair, ``a_pp / det``."""
    p = block[0]
    first = atom(1 / a[p, p])
    if len(block) == 1:
        return [first]
    q = block[1]
    det = atom(a[p, p] * a[q, q] - a[p, q] * a[p, q])
    return [first, atom(a[p, p] * atom(1 / det))]


def _eliminate(k, r, rows, skip: set, a: dict, y: list, multipliers: dict, atom) -> None:
    """Index k's Schur update of the entries and of y (``skip``: entries not needed, the second
    pivot of a pair); records the multipliers ``l_ik``."""
    for i in rows:
        multipliers[i, k] = atom(a[i, k] * r)
    for m, i in enumerate(rows):
        for j in rows[: m + 1]:
            if (i, j) not in skip:
                a[i, j] = a[j, i] = atom(a.get((i, j), 0) - multipliers[i, k] * a[j, k])
        y[i] = atom(y[i] - multipliers[i, k] * y[k])


def _is_prepared(e) -> bool:
    return e.is_Number or (e.is_Symbol and e.name.startswith("k["))
