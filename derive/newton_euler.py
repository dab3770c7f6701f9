"""Cbar(q, q_dot) q_dot by a recursive Newton-Euler pass, symbolically (eq. 31 at q_ddot = 0).

With no acceleration and no gravity, the joint forces of a Newton-Euler pass are exactly the
velocity-product forces ``Cbar(q, q_dot) q_dot``. Each link's angular velocity ``w``, its
angular acceleration ``dw`` and the acceleration ``a`` of its joint's origin, all in the link's
own frame, follow from its parent's by one relative rotation (outward pass); each link's force
and moment about its origin, from its masses and its child's by one rotation back (inward pass).
Every vector is a small expression of its parent's: nothing is expanded, and the size of the
result grows linearly with the number of links, where the Christoffel symbols' expanded
polynomials grow with the product of the chain's rotations.

The platform (link 0) turns about the world z axis only (Remark 1), so ``w_0 = (0, 0, psi_dot)``
and, with ``q_ddot = 0``, ``dw_0 = 0`` and ``a_0 = 0``: the translation rates never enter. A rigid
body adds ``I dw + w x I w`` about its centre of mass to the moment; a link's inertia about its
own joint axis (the paper's simplified rotational energy, eqs. 11-24) is not a rigid body and is
handled by Lagrange's equation on its energy term (:func:`axial_inertia_forces`).
"""

from __future__ import annotations

import sympy as sp

from . import rotations as rot
from .calculus import cross, matrix_derivative, product
from .kinematics import Kinematics
from .symbols import ModelSymbols


def _outward(kin: Kinematics, syms: ModelSymbols) -> list[tuple[sp.Matrix, ...]]:
    """``(w_i, dw_i, a_i)`` of every link, each in the link's own frame (a_i: the acceleration
    of the link's origin o_i at q_ddot = 0)."""
    rates = syms.qdot[3:]  # psi_dot, then the joints'
    w = sp.Matrix([0, 0, rates[0]])
    links = [(w, sp.zeros(3, 1), sp.zeros(3, 1))]
    for i in range(1, len(kin.chains)):
        w, dw, a = links[-1]
        back = rot.inverse(rot.relative(kin.chains[i - 1], kin.chains[i]))
        d = kin.offsets[i - 1]  # o_i - o_{i-1} in link i-1's frame
        a = a + cross(dw, d) + cross(w, cross(w, d))
        axis_rate = sp.Matrix(kin.axes[i]) * rates[i]
        w_in = rot.rotate_nested(back, w)
        dw = rot.rotate_nested(back, dw) + cross(w_in, axis_rate)
        links.append((w_in + axis_rate, dw, rot.rotate_nested(back, a)))
    return links


def newton_euler_forces(kin: Kinematics, syms: ModelSymbols) -> sp.Matrix:
    """The velocity-product forces of the point masses and rigid bodies: x, y, z (world frame),
    psi, the joints."""
    links = _outward(kin, syms)
    count = len(links)
    force = [sp.zeros(3, 1) for _ in range(count)]
    moment = [sp.zeros(3, 1) for _ in range(count)]
    for m in kin.masses:
        w, dw, a = links[m.link]
        r = m.offset
        f = syms.parameter(m.name) * (a + cross(dw, r) + cross(w, cross(w, r)))
        force[m.link] += f
        moment[m.link] += cross(r, f)
    for body in kin.bodies:
        w, dw, _ = links[body.link]
        moment[body.link] += product(body.tensor, dw) + cross(w, product(body.tensor, w))
    torques = [sp.Integer(0)] * count
    for i in reversed(range(count)):
        if i + 1 < count:
            to_parent = rot.relative(kin.chains[i], kin.chains[i + 1])
            f_child = rot.rotate_nested(to_parent, force[i + 1])
            force[i] += f_child
            moment[i] += rot.rotate_nested(to_parent, moment[i + 1]) + cross(
                kin.offsets[i], f_child
            )
        torques[i] = product(sp.Matrix(kin.axes[i]).T, moment[i])[0, 0]
    platform = rot.rotate_nested(kin.chains[0], force[0])
    return sp.Matrix(list(platform) + torques)


def axial_inertia_forces(rows, syms: ModelSymbols) -> sp.Matrix:
    """The velocity-product forces of the links' inertias about their own joint axes, from
    ``(I_i, [a_j . a_i for each rotation j])`` (``dynamics.inertia_rows``).

    Their energy ``1/2 I_i s^2`` with ``s = w . q_dot``, ``w = (0, 0, 0, a_j . a_i ...)``, is not
    a rigid body's, so Lagrange's equation is applied to it directly: with
    ``w_dot = sum_k dw/dq_k q_dot_k``, the forces at q_ddot = 0 are
    ``I_i ((w_dot . q_dot) w + s w_dot - s ds/dq)``. A row that does not depend on q (all the
    paper robot's) gives none."""
    q, qdot = syms.q, sp.Matrix(syms.qdot)
    n = len(q)
    forces = sp.zeros(n, 1)
    for inertia, row in rows:
        w = sp.Matrix([0] * (n - len(row)) + list(row))
        moving = [k for k in range(n) if w.has(q[k])]
        if not moving:
            continue
        s = product(w.T, qdot)[0, 0]
        dw = {k: matrix_derivative(w, q[k]) for k in moving}
        w_dot = sum((dw[k] * qdot[k] for k in moving), sp.zeros(n, 1))
        forces += inertia * (product(w_dot.T, qdot)[0, 0] * w + s * w_dot)
        for k in moving:
            forces[k] -= inertia * s * product(dw[k].T, qdot)[0, 0]
    return forces
