"""The reference-velocity model ``mu_ref = M(q) mu_dot + C(q, mu) mu + g(q)`` (eqs. 35-50).

With ``q_dot = T mu`` (eq. 4), ``q_ddot = T mu_dot + T_dot mu`` (eq. 34) and generalized forces
``f_tau = T^T tau`` (power balance ``f_tau . mu = tau . q_dot``; the paper's ``T^-1`` is the same
matrix because T is orthogonal), the actuator loops ``f_tau = Gp mu_ref - Gb mu - Gd mu_dot``
(eq. 46, Gb the whole coefficient of mu) give

    M = Gp^-1 (T^T Mbar T + Gd),  C = Gp^-1 (T^T (Cbar T + Mbar T_dot) + Gb),  g = Gp^-1 T^T gbar.

Reduction used here: the Lagrangian is invariant under a rotation of the whole robot about the
world z axis through the platform (a change of psi) and under translations, and mu is measured in
the platform's yaw frame, so T^T Mbar T, T^T (Cbar T + Mbar T_dot) and T^T gbar do not depend on
x, y, z, psi. They are therefore evaluated at psi = 0, where T = I: exactly, and without the
trigonometric identities that the products would otherwise need. The tests check the unreduced
products at random psi against this form and against an independent CasADi derivation.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .calculus import product
from .dynamics import JointSpaceDynamics
from .simplify import substitute
from .symbols import ModelSymbols


@dataclass(frozen=True)
class ReferenceVelocityModel:
    M: sp.Matrix
    C: sp.Matrix
    C_mu: sp.Matrix  # C(q, mu) mu, simplified as a vector
    g: sp.Matrix
    C_expanded: sp.Matrix  # C from the Christoffel-symbol form of Cbar


def reference_velocity_model(
    syms: ModelSymbols, dyn: JointSpaceDynamics, T: sp.Matrix, T_dot: sp.Matrix
) -> ReferenceVelocityModel:
    psi = syms.q[3]
    at_zero_yaw = {psi: 0}
    velocity = dict(zip(syms.qdot, syms.mu))  # q_dot = T(0) mu = mu at psi = 0
    n = len(syms.q)

    def at_zero(M: sp.Matrix, rule: dict) -> sp.Matrix:
        # Cbar q_dot may be the recursive form, nested: each shared subtree substituted once
        return sp.Matrix(M.rows, M.cols, substitute(list(M), rule))

    Mbar = at_zero(dyn.Mbar, at_zero_yaw)
    Cbar_mu = at_zero(dyn.Cbar_qdot, at_zero_yaw | velocity)
    T_dot0 = at_zero(T_dot, at_zero_yaw)
    assert T.xreplace(at_zero_yaw) == sp.eye(n)
    inv_gp = sp.diag(*[1 / g for g in syms.gains["Gp"]])
    Gb, Gd = sp.diag(*syms.gains["Gb"]), sp.diag(*syms.gains["Gd"])
    mu = sp.Matrix(syms.mu)

    def C(Cbar: sp.Matrix) -> sp.Matrix:
        Cbar = at_zero(Cbar, at_zero_yaw | velocity)
        return product(inv_gp, Cbar + product(Mbar, T_dot0) + Gb)

    C_expanded = C(dyn.Cbar_expanded)
    return ReferenceVelocityModel(
        M=product(inv_gp, Mbar + Gd),
        C=C_expanded if dyn.Cbar is dyn.Cbar_expanded else C(dyn.Cbar),
        C_mu=product(inv_gp, Cbar_mu + product(Mbar, product(T_dot0, mu)) + product(Gb, mu)),
        g=product(inv_gp, at_zero(dyn.gbar, at_zero_yaw)),
        C_expanded=C_expanded,
    )
