"""A linear solve ``A x = b`` unrolled into straight-line code: the sparse LDL^T factorization of
a symmetric positive definite A whose structural zeros are known (eq. 49 solved for mu_dot).

As Pinocchio's ABA exploits the kinematic tree, this exploits the structure of the derived
matrix: only its structural nonzeros are ever touched, the elimination order is chosen for the
least fill-in, and a pivot or a multiplier that depends on the parameters only is a prepared
constant (a constant diagonal entry costs no division at run time). No pivoting: A is symmetric
positive definite, so every pivot ``d_k`` of LDL^T is positive, at least A's smallest eigenvalue
(it is a Schur complement of A), and the factorization is backward stable without row exchanges.

Right-looking elimination; for each eliminated index k, with ``u_i = a_ik`` its remaining
neighbours::

    r_k = 1 / a_kk,  l_ik = u_i r_k,  a_ij -= l_ik u_j,  b_i -= l_ik b_k   (forward: L y = b)
    x_k = b_k r_k - sum_i l_ik x_i                                        (backward, reverse order)
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp


def elimination_order(pattern: set, n: int, constant: set) -> list[int]:
    """Greedy minimum fill-in: next the index whose elimination adds the fewest new entries,
    then the one with fewest neighbours, then a constant pivot, then the lowest index.
    ``pattern`` holds the structural nonzeros ``(i, j)``, i != j, both orders."""
    edges = {i: {j for j in range(n) if (i, j) in pattern} for i in range(n)}
    order, left = [], set(range(n))

    def fill(k):
        nb = sorted(edges[k] & left)
        return sum(1 for a in nb for b in nb if a < b and b not in edges[a])

    while left:
        k = min(left, key=lambda k: (fill(k), len(edges[k] & left), k not in constant, k))
        nb = edges[k] & left
        for a in nb:
            edges[a] |= nb - {a}
        order.append(k)
        left.remove(k)
    return order


def ldl_solve(
    A: dict, b: list, fold: Callable[[sp.Expr], sp.Expr]
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Symbol]]:
    """Straight-line code for ``x = A^-1 b``.

    ``A``: the nonzero entries ``{(i, j): expression}`` of the lower triangle (i >= j), including
    the diagonal; ``b``: n expressions. ``fold(e)`` turns an expression of prepared constants
    into one prepared constant (and returns any other expression unchanged). Returns
    ``(assignments, x)``: ``(symbol, expression)`` in evaluation order (symbols are Dummies for
    the caller to name) and the symbols holding x."""
    n = len(b)
    a = {}  # current entries, both orders, as atoms
    code: list[tuple[sp.Symbol, sp.Expr]] = []
    named: dict[sp.Expr, sp.Symbol] = {}  # equal entries (x and y often couple alike): once

    def atom(e):
        e = fold(e)
        if e.is_Atom:
            return e
        if e not in named:
            named[e] = sp.Dummy(real=True)
            code.append((named[e], e))
        return named[e]

    for (i, j), e in A.items():
        a[i, j] = a[j, i] = atom(e)
    constant = {k for k in range(n) if a[k, k].is_Number or _is_prepared(a[k, k])}
    pattern = {key for key in a if key[0] != key[1]}
    order = elimination_order(pattern, n, constant)
    y = [atom(e) for e in b]
    done, multipliers, reciprocals = set(), {}, {}
    for k in order:
        done.add(k)
        reciprocals[k] = r = atom(1 / a[k, k])
        neighbours = [i for i in order if i not in done and (i, k) in a]
        for i in neighbours:
            multipliers[i, k] = atom(a[i, k] * r)
        for i in neighbours:
            for j in neighbours:
                if order.index(j) <= order.index(i):
                    a[i, j] = a[j, i] = atom(a.get((i, j), 0) - multipliers[i, k] * a[j, k])
            y[i] = atom(y[i] - multipliers[i, k] * y[k])
    x: dict[int, sp.Expr] = {}
    for k in reversed(order):
        later = [i for (i, kk) in multipliers if kk == k]
        x[k] = atom(y[k] * reciprocals[k] - sp.Add(*[multipliers[i, k] * x[i] for i in later]))
    return code, [x[k] for k in range(n)]


def _is_prepared(e) -> bool:
    return e.is_Symbol and e.name.startswith("k[")
