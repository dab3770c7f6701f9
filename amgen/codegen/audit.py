"""Derivation audit: the paper's printed equations against our derivation, entry by entry.

The printed equations are transcribed here *only* to be compared with; nothing in the pipeline
uses them. Each entry is compared numerically at random points (coordinates, rates and
parameters drawn at random), which is exact for our purpose: two different trigonometric
polynomials differ at random points. Every disagreement must have an explanation in
:data:`EXPLANATIONS`; one without is reported as UNEXPLAINED (and fails the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy as sp
from amgen.derive import RobotModel
from amgen.derive.calculus import matrix_derivative
from amgen.derive.dynamics import inertia_rows
from sympy.printing.str import StrPrinter

from .order import ordered_terms

TOLERANCE = 1e-9


@dataclass(frozen=True)
class Entry:
    equation: str
    quantity: str
    index: str
    printed: sp.Expr
    derived: sp.Expr
    agrees: bool
    explanation: str


AUDITED_ROBOT = "paper"  # the robot whose equations (5-50) the paper prints


def applies_to(model: RobotModel) -> bool:
    """Whether the paper prints this robot's equations (only then is there something to audit)."""
    return model.name == AUDITED_ROBOT


def _printed_equations(model: RobotModel):
    """``(equation, quantity, printed matrix, derived matrix)`` for the paper robot."""
    s = model.symbols
    x, y, z, psi, q1, q2, q3 = s.q
    xd, yd, zd, psid, q1d, q2d, q3d = s.qdot
    vf, vl, ve, w = s.mu[:4]
    p = {
        name: s.parameter(name)
        for name in ("l1", "l2", "l3", "m_u", "m1", "m2", "m3", "I_u", "I1", "I2", "I3", "g0")
    }
    l1, l2, l3 = p["l1"], p["l2"], p["l3"]
    S, C = sp.sin, sp.cos
    s1, c1, s2, c2 = S(psi + q1), C(psi + q1), S(q2), C(q2)
    s23, c23 = S(q2 + q3), C(q2 + q3)
    qv, qdv, mu = sp.Matrix(s.q), sp.Matrix(s.qdot), sp.Matrix(s.mu)
    pos = model.positions
    vel = {k: v.jacobian(qv) * qdv for k, v in pos.items()}
    jac = {k: v.jacobian(qv) for k, v in pos.items()}
    rows = {
        i: sp.Matrix([[0, 0, 0] + r])
        for i, (_, r) in enumerate(inertia_rows(model.description, s, model.kinematics))
    }
    dyn, ref = model.dynamics, model.reference

    yield (
        "5",
        "xi_dot = J mu",
        sp.Matrix(
            [
                vf * C(psi)
                - vl * S(psi)
                - (w + s.mu[4]) * s1 * (l2 * s2 + l3 * s23)
                + s.mu[5] * c1 * (l2 * c2 + l3 * c23)
                + s.mu[6] * c1 * (l3 * c23),
                vf * S(psi)
                + vl * C(psi)
                + (w + s.mu[4]) * c1 * (l2 * s2 + l3 * s23)
                + s.mu[5] * s1 * (l2 * c2 + l3 * c23)
                + s.mu[6] * s1 * (l3 * c23),
                ve + s.mu[5] * l2 * s2 + (s.mu[5] + s.mu[6]) * l3 * s23,
                w + s.mu[4],
            ]
        ),
        model.J * mu,
    )
    yield "6", "p1", sp.Matrix([x, y, z - l1]), pos["m1"]
    yield "6", "v1", sp.Matrix([xd, yd, zd]), vel["m1"]
    yield "7", "p2", sp.Matrix([x + l2 * c1 * s2, y + l2 * s1 * s2, z - l1 - l2 * c2]), pos["m2"]
    yield (
        "7",
        "v2",
        sp.Matrix(
            [
                xd - l2 * s1 * s2 * (psid + q1d) + l2 * c1 * c2 * q2d,
                yd + l2 * c1 * s2 * (psid + q1d) + l2 * s1 * c2 * q2d,
                zd + l2 * s2 * q2d,
            ]
        ),
        vel["m2"],
    )
    arm = l2 * s2 + l3 * s23
    yield "8", "p3", sp.Matrix([x + c1 * arm, y + s1 * arm, z - l1 - l2 * c2 - l3 * c23]), pos["m3"]
    yield (
        "8",
        "v3",
        sp.Matrix(
            [
                xd - s1 * arm * (psid + q1d) + c1 * ((l2 * c2 + l3 * c23) * q2d + l3 * c23 * q3d),
                yd + c1 * arm * (psid + q1d) + s1 * ((l2 * c2 + l3 * c23) * q2d + l3 * c23 * q3d),
                zd + arm * q2d + l3 * c23 * q3d,
            ]
        ),
        vel["m3"],
    )
    yield "18", "Jw1", sp.Matrix([[0, 0, 0, 1, 1, 0, 0]]), rows[1]
    yield (
        "20",
        "Jv2",
        sp.Matrix(
            [
                [1, 0, 0, -l2 * s1 * c2, -l2 * s1 * c2, -l2 * c1 * s2, 0],
                [0, 1, 0, l2 * c1 * c2, l2 * c1 * c2, -l2 * s1 * s2, 0],
                [0, 0, 1, 0, 0, l2 * c2, 0],
            ]
        ),
        jac["m2"],
    )
    yield "20", "Jw2", sp.Matrix([[0, 0, 0, 0, 0, 1, 0]]), rows[2]
    reach = l2 * c2 + l3 * c23
    yield (
        "22",
        "Jv3",
        sp.Matrix(
            [
                [1, 0, 0, -s1 * reach, -s1 * reach, -c1 * arm, -l3 * c1 * s23],
                [0, 1, 0, c1 * reach, c1 * reach, -l2 * s1 * s2, -l3 * s1 * s23],
                [0, 0, 1, 0, 0, reach, l3 * c23],
            ]
        ),
        jac["m3"],
    )
    yield "22", "Jw3", sp.Matrix([[0, 0, 0, 0, 0, 1, 1]]), rows[3]
    kinetic = (
        p["m_u"] * (xd**2 + yd**2 + zd**2)
        + p["I_u"] * psid**2
        + p["I1"] * (psid + q1d) ** 2
        + p["I2"] * q2d**2
        + p["I3"] * (q2d + q3d) ** 2
        + sum(p[m] * (vel[m].T * vel[m])[0] for m in ("m1", "m2", "m3"))
    ) / 2
    yield (
        "16, 23-24",
        "K (with the derived v_i)",
        sp.Matrix([kinetic]),
        sp.Matrix([dyn.kinetic_energy]),
    )
    potential = p["g0"] * (p["m_u"] * z + sum(p[m] * pos[m][2] for m in ("m1", "m2", "m3")))
    yield "25", "U", sp.Matrix([potential]), sp.Matrix([dyn.potential_energy])
    yield "33", "gbar = -dU/dq", -sp.Matrix([potential]).jacobian(qv).T, dyn.gbar
    dMbar = [matrix_derivative(dyn.Mbar, qk) for qk in s.q]  # dMbar/dq_k, as Mbar.diff(q_k)
    Mdot = sum((dM * qdk for dM, qdk in zip(dMbar, s.qdot)), sp.zeros(7, 7))
    c32 = (
        Mdot
        - sp.Matrix(
            [[sum(qdv[i] * dMbar[k][i, j] for i in range(7)) for j in range(7)] for k in range(7)]
        )
        / 2
    )
    yield "32", "Cbar q_dot", c32 * qdv, dyn.Cbar_qdot
    yield "32", "Cbar (matrix)", c32, dyn.Cbar
    T, Tdot = model.T, model.T_dot
    Gd = sp.diag(*s.gains["Gd"])
    Cbar_mu = dyn.Cbar.xreplace(dict(zip(s.qdot, T * mu)))
    # Gp is diagonal; T (eq. 4) rotates the planar velocities by psi, so its inverse is its
    # transpose (SymPy's Gauss-Jordan inverse leaves 1/cos(psi) - sin(psi)**2/cos(psi))
    Gp_inv, T_inv = sp.diag(*[1 / g for g in s.gains["Gp"]]), T.T
    yield "48, 50", "M", Gp_inv * (T_inv * dyn.Mbar * T + Gd), ref.M
    yield "48, 50", "C", Gp_inv * (T_inv * Cbar_mu * T + T_inv * dyn.Mbar * Tdot + Gd), ref.C
    yield "48, 50", "g", Gp_inv * T_inv * dyn.gbar, ref.g
    yield from _actuator_equations()


def _actuator_equations():
    """(36)-(39): the servo torque from the motor model and its PD velocity loop."""
    ka, ra, kb, kp, kd, qref, qd, qdd, v = sp.symbols(
        "k_a r_a k_b k_p k_d qdot_ref qdot qddot v_t", real=True
    )
    motor = ka / ra * (v - kb * qd)  # (36)
    torque = motor.subs(v, kp * (qref - qd) - kd * qdd)  # (37) in (36)
    yield (
        "38",
        "tau_i",
        sp.Matrix([ka / ra * (kp * qref - (kp - kb) * qd - kd * qdd)]),
        sp.Matrix([torque]),
    )
    Gp, Gb, Gd = ka * kp / ra, ka * kb / ra, ka * kd / ra
    yield "39", "tau_a", sp.Matrix([Gp * qref - (Gp + Gb) * qd - Gd * qdd]), sp.Matrix([torque])


EXPLANATIONS = {
    (
        "8",
        "v3",
        "2",
    ): "typo: the q3_dot term of the vertical velocity is l3*sin(q2 + q3) q3_dot (the time "
    "derivative of -l3*cos(q2 + q3) in p3), printed with a cosine.",
    (
        "20",
        "Jv2",
        "*",
    ): "(20) is not the Jacobian of p2 in (7): its entries are those of a link angle measured "
    "from the horizontal (sin and cos of q2 swapped), the convention of the real robot's "
    "data; with (7)'s convention the columns are dp2/dq as derived.",
    (
        "22",
        "Jv3",
        "*",
    ): "like (20): sin and cos of q2, q2 + q3 swapped relative to p3 in (8); entry (1, 5) also "
    "drops the l3*sin(q2 + q3) term.",
    (
        "33",
        "gbar = -dU/dq",
        "*",
    ): "sign: with tau = Mbar q_ddot + Cbar q_dot + gbar (31), Euler-Lagrange gives "
    "gbar = +dU/dq; (33) prints -dU/dq.",
    (
        "32",
        "Cbar (matrix)",
        "*",
    ): "(32) is a valid factorization of the Coriolis vector (the row above agrees) but "
    "not the Christoffel matrix; with it Mbar_dot - 2 Cbar is not skew-symmetric, "
    "which the stability analysis needs. We use the Christoffel form.",
    (
        "48, 50",
        "C",
        "*",
    ): "typo: the matrix that multiplies mu in f_tau (46) is G_fb (47), the whole coefficient "
    "of mu; (48)/(50) print G_fd there. Only the diagonal differs (by Gp^-1 (Gb - Gd)).",
    (
        "38",
        "tau_i",
        "0",
    ): "sign typo: substituting (37) into (36) gives -(k_p + k_b) qdot; (38) prints "
    "-(k_p - k_b). (39) is consistent with the corrected (38).",
}


def _explanation(equation, quantity, index) -> str:
    return EXPLANATIONS.get((equation, quantity, index)) or EXPLANATIONS.get(
        (equation, quantity, "*"), ""
    )


_FUNCTIONS = {sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan}


def _numeric(expr_matrix, symbols, points):
    """The matrix at each point (values of ``symbols``), all points at once: the expression tree
    walked with numpy arrays over the points, each distinct subexpression once."""
    values = dict(zip(symbols, np.array(points, dtype=float).T))
    memo: dict = {}

    def value(e):
        found = memo.get(e)
        if found is None:
            found = memo[e] = _evaluated(e, values, value)
        return found

    entries = np.array(
        [np.broadcast_to(value(e), len(points)) for e in expr_matrix], dtype=float
    ).reshape(*expr_matrix.shape, len(points))
    return [entries[..., k] for k in range(len(points))]


def _evaluated(e, values: dict, value):
    if e.is_Symbol:
        return values[e]
    if e.is_Number or e.is_NumberSymbol:
        return float(e)
    if e.is_Add:
        return sum(value(a) for a in e.args)
    if e.is_Mul:
        return math.prod(value(a) for a in e.args)
    if e.is_Pow:
        return np.power(value(e.base), float(e.exp))
    return _FUNCTIONS[e.func](value(e.args[0]))


def audit(model: RobotModel, seed: int = 0) -> list[Entry]:
    rng = np.random.default_rng(seed)
    entries = []
    for equation, quantity, printed, derived in _printed_equations(model):
        symbols = sorted(printed.free_symbols | derived.free_symbols, key=lambda v: v.name)
        points = [rng.uniform(0.3, 1.7, len(symbols)) for _ in range(5)]
        a, b = _numeric(printed, symbols, points), _numeric(derived, symbols, points)
        for i in range(printed.rows):
            for j in range(printed.cols):
                index = str(i) if printed.cols == 1 else f"{i}, {j}" if printed.rows > 1 else str(j)
                agrees = all(
                    abs(pa[i, j] - pb[i, j]) <= TOLERANCE * max(1.0, abs(pb[i, j]))
                    for pa, pb in zip(a, b)
                )
                entries.append(
                    Entry(
                        equation,
                        quantity,
                        index,
                        printed[i, j],
                        derived[i, j],
                        agrees,
                        "" if agrees else _explanation(equation, quantity, index),
                    )
                )
    return entries


class _Str(StrPrinter):
    """``sympy.sstr``, with the terms of each sum put in SymPy's order by :func:`ordered_terms`
    (the same text, in a third of the time of ``as_ordered_terms``)."""

    def _as_ordered_terms(self, expr, order=None):
        if (order or self.order) is None:
            return ordered_terms(expr)
        return super()._as_ordered_terms(expr, order)


def audit_context(model: RobotModel) -> dict:
    entries = audit(model)
    groups = {}
    for e in entries:
        groups.setdefault((e.equation, e.quantity), []).append(e)
    summary = [
        dict(equation=eq, quantity=qty, total=len(es), disagree=sum(not e.agrees for e in es))
        for (eq, qty), es in groups.items()
    ]
    disagreements, text = [], _Str().doprint
    for (equation, quantity), es in groups.items():
        wrong = [e for e in es if not e.agrees]
        for explanation in dict.fromkeys(e.explanation or "UNEXPLAINED" for e in wrong):
            disagreements.append(
                dict(
                    equation=equation,
                    quantity=quantity,
                    explanation=explanation,
                    entries=[
                        dict(index=e.index, printed=text(e.printed), derived=text(e.derived))
                        for e in wrong
                        if (e.explanation or "UNEXPLAINED") == explanation
                    ],
                )
            )
    return dict(
        robot=model.name,
        summary=summary,
        disagreements=disagreements,
        total=sum(s["disagree"] for s in summary),
        unexplained=sum(
            len(d["entries"]) for d in disagreements if d["explanation"] == "UNEXPLAINED"
        ),
    )
