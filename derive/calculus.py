"""Derivatives and matrix products of the derivation's trees, without SymPy's assumption queries.

SymPy's ``diff`` asks ``is_zero`` of every intermediate derivative, and a product with a zero
factor asks ``is_finite`` of all the other factors; each query walks the whole subtree. On the
derivation's large trees (mass matrices, Newton-Euler vectors) these queries were about a third of
the derivation time of a 6-joint chain. The functions here build the same expressions (the
product rule, the chain rule and the canonical constructors in SymPy's own order, so the
results are equal to SymPy's, tests/test_calculus.py) and leave the zero terms out instead of
asking about them. Every symbol of the derivation is finite (real), so dropping ``0 * x`` is exact.
"""

from __future__ import annotations

import sympy as sp

_ZERO = sp.Integer(0)


def derivative(expr: sp.Expr, x: sp.Symbol, memo: dict | None = None) -> sp.Expr:
    """``d expr / d x``, equal to ``expr.diff(x)``, for trees of sums, products, powers with a
    constant exponent, sines and cosines (anything else is left to SymPy). ``memo`` may be
    shared between calls with the same ``x``: each distinct subtree is differentiated once."""
    memo = {} if memo is None else memo

    def d(e):
        found = memo.get(e)  # one hash of e (Basic.__hash__ is Python) where `in` and [] take two
        if found is not None:
            return found
        if e.is_Symbol:
            result = sp.Integer(e == x)
        elif e.is_Number:
            result = _ZERO
        elif e.is_Add:
            result = sp.Add(*[d(a) for a in e.args])
        elif e.is_Mul:
            factors = e.args
            terms = []
            for i, a in enumerate(factors):
                da = d(a)
                if da != 0:  # the Leibniz rule, one differentiated factor per term
                    terms.append(sp.Mul(*factors[:i], da, *factors[i + 1 :]))
            result = sp.Add(*terms)
        elif e.is_Pow and not e.exp.has(x):
            base = d(e.base)  # Pow._eval_derivative with a constant exponent
            result = e * (base * e.exp / e.base) if base != 0 else _ZERO
        elif isinstance(e, (sp.sin, sp.cos)):
            inner = d(e.args[0])
            result = e.fdiff(1) * inner if inner != 0 else _ZERO
        else:
            result = e.diff(x)
        memo[e] = result
        return result

    return d(expr)


def matrix_derivative(M: sp.Matrix, x: sp.Symbol) -> sp.Matrix:
    """``M.diff(x)`` entry by entry (:func:`derivative`, one memo for the matrix)."""
    memo: dict = {}
    return M.applyfunc(lambda e: derivative(e, x, memo))


def product(A: sp.Matrix, B: sp.Matrix) -> sp.Matrix:
    """``A * B`` over the structurally nonzero pairs of entries only."""
    if A.cols != B.rows:
        raise ValueError(f"product of {A.shape} and {B.shape} matrices")

    def entry(i, j):
        terms = [A[i, k] * B[k, j] for k in range(A.cols) if A[i, k] != 0 and B[k, j] != 0]
        return sp.Add(*terms)

    return sp.Matrix(A.rows, B.cols, entry)


def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    """``a.cross(b)`` of 3-vectors, without the products with a zero component."""

    def times(u, v):
        return u * v if u != 0 and v != 0 else _ZERO

    return sp.Matrix([times(a[i], b[j]) - times(a[j], b[i]) for i, j in ((1, 2), (2, 0), (0, 1))])
