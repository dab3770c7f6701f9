"""Regressor form of the reference-velocity model: ``mu_ref = Y(q, mu, mu_dot) theta`` (eqs. 49-53).

Row i of eq. 49 times Gp_i is ``[(T^T Mbar T + Gd) mu_dot + (T^T (Cbar T + Mbar T_dot) + Gb) mu
+ T^T gbar]_i``, a polynomial in the physical parameters. It is rewritten in a canonical basis of
state functions: sines and cosines of single coordinates (``expand_trig``), at most one sine of
each coordinate per term (``sin^2 = 1 - cos^2``), times velocities and accelerations. Such
monomials are linearly independent functions, so every distinct coefficient is identifiable.
Coefficients equal up to a rational factor are one parameter (its regressor column the sum of
their monomials). Dividing row i by its own Gp_i makes the model linear in

    theta = [coefficient / Gp_i for each row i and each distinct coefficient of that row],

the *base parameters*; Y (n x p) is block-sparse, row i using only row i's entries of theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from .simplify import leaves, monomial_coefficients, ring_polynomial
from .symbols import ModelSymbols


@dataclass(frozen=True)
class Regressor:
    Y: sp.Matrix  # n x p, functions of q, mu, mu_dot (no parameters)
    theta: sp.Matrix  # p x 1, functions of the physical parameters
    rows: tuple[int, ...]  # the row of eq. 49 each theta entry belongs to
    names: tuple[str, ...]  # theta_<row>_<k>


def _row_polynomial(row: sp.Expr, state: frozenset) -> dict:
    """The canonical form of ``row``: ``{state monomial: its coefficient}``.

    Each sine and cosine is expanded on its own into sines and cosines of single coordinates
    (``expand_trig``), and the product out of all terms is formed in a sparse polynomial ring
    over those, the state symbols and the parameters (``sympy.polys.rings``): the same result as
    expanding the expression tree, without building the intermediate trees. Then
    ``sin^2 = 1 - cos^2`` leaves at most one power of each sine per term (:func:`_reduce_sines`).
    """
    trig = row.atoms(sp.sin, sp.cos)
    row = row.xreplace({f: sp.expand_trig(f) for f in trig})
    angles = sorted({f.args[0] for f in row.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
    pairs = [sp.sin(a) for a in angles] + [sp.cos(a) for a in angles]
    gens = pairs + [g for g in leaves(row) if g not in frozenset(pairs)]
    poly = _reduce_sines(ring_polynomial(row, gens), len(angles))
    return monomial_coefficients(poly, state)


def _reduce_sines(poly, k: int):
    """``sin^(2h + r) = (1 - cos^2)^h sin^r`` for each angle (generator i its sine, k + i its
    cosine): the remainder of the division by the ``sin^2 + cos^2 - 1``, term by term."""
    ring = poly.ring
    for i in range(k):
        parts: dict = {}  # h -> the terms with sin^(2h + r), as sin^r
        for exponents, number in poly.items():
            h, r = divmod(exponents[i], 2)
            parts.setdefault(h, {})[exponents[:i] + (r,) + exponents[i + 1 :]] = number
        one_minus_cos2 = 1 - ring.gens[k + i] ** 2
        poly = sum(
            (ring.from_dict(terms) * one_minus_cos2**h for h, terms in parts.items()), ring.zero
        )
    return poly


def _normalized(coefficient: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """``coefficient = scale * primitive`` with a rational scale and a sign-normalized primitive."""
    scale, primitive = sp.expand(coefficient).as_content_primitive()
    if primitive.could_extract_minus_sign():
        scale, primitive = -scale, sp.expand(-primitive)
    return scale, primitive


def regressor(syms: ModelSymbols, M: sp.Matrix, C_mu: sp.Matrix, g: sp.Matrix) -> Regressor:
    """Y and theta from the reference-velocity model (M, C mu, g as derived, each row / Gp_i)."""
    state = frozenset(syms.state())
    mu_dot = sp.Matrix(syms.mu_dot)
    columns, thetas, rows, names = [], [], [], []
    n = len(syms.q)
    inertial = M * mu_dot
    for i in range(n):
        Gp = syms.gains["Gp"][i]
        coefficients = _row_polynomial(inertial[i] + C_mu[i] + g[i], state)
        groups: dict = {}  # normalized coefficient -> the terms of its regressor column
        for monomial, coefficient in coefficients.items():
            coefficient = Gp * coefficient
            if sp.expand(coefficient) == 0:
                continue
            scale, primitive = _normalized(coefficient)
            groups.setdefault(primitive, []).append(scale * monomial)
        for k, primitive in enumerate(sorted(groups, key=sp.default_sort_key)):
            column = sp.zeros(n, 1)
            column[i] = sp.Add(*groups[primitive])
            columns.append(column)
            thetas.append(primitive / Gp)
            rows.append(i)
            names.append(f"theta_{i}_{k}")
    return Regressor(sp.Matrix.hstack(*columns), sp.Matrix(thetas), tuple(rows), tuple(names))


def _parameter_jacobian(theta: sp.Matrix, params) -> sp.Matrix:
    """``theta.jacobian(params)``, differentiating each entry only by the parameters it contains
    (each theta entry holds a few of them: the other derivatives are zeros)."""
    column = {p: j for j, p in enumerate(params)}
    jac = sp.zeros(len(theta), len(params))
    for i, entry in enumerate(theta):
        for p in entry.free_symbols & column.keys():
            jac[i, column[p]] = entry.diff(p)
    return jac


def identifiability(reg: Regressor, syms: ModelSymbols, values: list[float]) -> dict:
    """Which physical parameters theta determines: the rank of d theta / d p at ``values`` (in
    ``syms.parameters`` order), the parameters that appear in no theta, and a basis of the
    parameter directions that leave theta unchanged (the unidentifiable combinations)."""
    params = syms.parameters
    jac = np.array(
        sp.lambdify(params, _parameter_jacobian(reg.theta, params), "numpy")(*values), dtype=float
    )
    scaled = jac * np.array([abs(v) if v else 1.0 for v in values])  # relative perturbations
    rank = int(np.linalg.matrix_rank(scaled, tol=1e-9 * np.abs(scaled).max()))
    _, _, vt = np.linalg.svd(scaled)
    absent = [p.name for p in params if all(p not in t.free_symbols for t in reg.theta)]
    null = [
        {params[j].name: round(float(v), 3) for j, v in enumerate(row) if abs(v) > 1e-6}
        for row in vt[rank:]
    ]
    return {"parameters": len(params), "rank": rank, "absent": absent, "null_directions": null}
