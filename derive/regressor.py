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

from .simplify import reduce_pythagorean, split_coefficient
from .symbols import ModelSymbols


@dataclass(frozen=True)
class Regressor:
    Y: sp.Matrix  # n x p, functions of q, mu, mu_dot (no parameters)
    theta: sp.Matrix  # p x 1, functions of the physical parameters
    rows: tuple[int, ...]  # the row of eq. 49 each theta entry belongs to
    names: tuple[str, ...]  # theta_<row>_<k>


def _canonical(expr: sp.Expr) -> sp.Expr:
    """Expand trigonometric sums and keep at most one power of each sine (sin^2 = 1 - cos^2)."""
    return reduce_pythagorean(sp.expand_trig(expr))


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
    for i in range(n):
        Gp = syms.gains["Gp"][i]
        row = _canonical(sp.expand(Gp * ((M * mu_dot)[i] + C_mu[i] + g[i])))
        coefficients: dict = {}  # monomial -> its whole coefficient
        for term in sp.Add.make_args(row):
            coefficient, monomial = split_coefficient(term, state)
            coefficients[monomial] = coefficients.get(monomial, 0) + coefficient
        groups: dict = {}  # normalized coefficient -> its regressor column
        for monomial, coefficient in coefficients.items():
            if sp.expand(coefficient) == 0:
                continue
            scale, primitive = _normalized(coefficient)
            groups[primitive] = groups.get(primitive, 0) + scale * monomial
        for k, primitive in enumerate(sorted(groups, key=sp.default_sort_key)):
            column = sp.zeros(n, 1)
            column[i] = groups[primitive]
            columns.append(column)
            thetas.append(primitive / Gp)
            rows.append(i)
            names.append(f"theta_{i}_{k}")
    return Regressor(sp.Matrix.hstack(*columns), sp.Matrix(thetas), tuple(rows), tuple(names))


def identifiability(reg: Regressor, syms: ModelSymbols, values: list[float]) -> dict:
    """Which physical parameters theta determines: the rank of d theta / d p at ``values`` (in
    ``syms.parameters`` order), the parameters that appear in no theta, and a basis of the
    parameter directions that leave theta unchanged (the unidentifiable combinations)."""
    params = syms.parameters
    jac = np.array(
        sp.lambdify(params, reg.theta.jacobian(sp.Matrix(params)), "numpy")(*values), dtype=float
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
