"""Mbar(q) by the composite-rigid-body algorithm, symbolically (eq. 24 in recursive form).

The expanded mass matrix (:func:`derive.dynamics.mass_matrix`) has entries whose size grows
with the product of the chain's rotations. Here nothing is expanded: every quantity is a small
expression of its neighbour's, as in Featherstone's CRBA.

Rotation k (0: psi, k: joint k) turns link k about its axis ``a_k``, constant in link k's frame.
The masses on links k, k + 1, ... form *composite body* k; about the origin o_k, in link k's
frame, it has the first moment ``h_k = sum m_i r_i`` and the rotational inertia ``K_k =
sum m_i ((r_i . r_i) I - r_i r_i^T) + sum of the rigid bodies' own tensors`` (``r_i = p_i -
o_k``). Both follow from composite body k + 1's by one relative rotation R and the offset ``d_k
= o_{k+1} - o_k``, from the tip of the chain to the platform:

    h_k = own + m_{k+1} d_k + R h_{k+1}
    K_k = own + R K_{k+1} R^T + m_{k+1} ((d.d) I - d d^T) + 2 (d . R h_{k+1}) I
          - d (R h_{k+1})^T - (R h_{k+1}) d^T

A unit rate of rotation k moves composite body k with the linear momentum ``f = a_k x h_k``
and the angular momentum about o_k ``n = K_k a_k``. Carried inward to link j's frame (``f``
rotated, ``n`` rotated plus ``d_j x f``), ``Mbar_jk = a_j . n`` for every rotation j <= k, and
the translation-rotation block is ``f`` of each rotation in the world frame. The links' axial
inertias (the paper's simplified rotational energy, eqs. 11-24) add ``I_i (a_j . a_i) (a_k .
a_i)`` as in the expanded form.
"""

from __future__ import annotations

import sympy as sp

from . import rotations as rot
from .calculus import cross, product
from .kinematics import Kinematics
from .symbols import ModelSymbols


def composite_mass_matrix(syms: ModelSymbols, kin: Kinematics, axial_inertias) -> sp.Matrix:
    """Mbar(q) in composite-rigid-body form; ``axial_inertias`` as
    :func:`derive.dynamics.inertia_rows` gives them."""
    n = len(syms.q)
    mass, h, K = _composite_bodies(kin, syms)
    Mbar = sp.zeros(n, n)
    for t in range(3):
        Mbar[t, t] = mass[0]
    for k in range(len(kin.chains)):
        axis = sp.Matrix(kin.axes[k])
        f, moment = cross(axis, h[k]), product(K[k], axis)
        world = rot.rotate_nested(kin.chains[k], f)
        for t in range(3):
            Mbar[t, 3 + k] = Mbar[3 + k, t] = world[t]
        for j in reversed(range(k + 1)):
            if j < k:
                step = rot.relative(kin.chains[j], kin.chains[j + 1])
                f = rot.rotate_nested(step, f)
                moment = rot.rotate_nested(step, moment) + cross(kin.offsets[j], f)
            entry = product(sp.Matrix(kin.axes[j]).T, moment)[0, 0]
            entry += sum(
                (inertia * row[j] * row[k] for inertia, row in axial_inertias), sp.Integer(0)
            )
            Mbar[3 + j, 3 + k] = Mbar[3 + k, 3 + j] = entry
    return Mbar


def _composite_bodies(kin: Kinematics, syms: ModelSymbols):
    """``(mass, h, K)`` of every composite body, by link (see the module docstring)."""
    count = len(kin.chains)
    mass = [sp.Integer(0)] * count
    h = [sp.zeros(3, 1) for _ in range(count)]
    K = [sp.zeros(3, 3) for _ in range(count)]
    for k in reversed(range(count)):
        for m in kin.masses:
            if m.link == k:
                value = syms.parameter(m.name)
                mass[k] += value
                h[k] += value * m.offset
                K[k] += _point_inertia(value, m.offset)
        for body in kin.bodies:
            if body.link == k:
                K[k] += body.tensor
        if k + 1 < count:
            step = rot.relative(kin.chains[k], kin.chains[k + 1])
            d, child = kin.offsets[k], rot.rotate_nested(step, h[k + 1])
            mass[k] += mass[k + 1]
            h[k] += mass[k + 1] * d + child
            K[k] += (
                _rotated_inertia(step, K[k + 1])
                + _point_inertia(mass[k + 1], d)
                + 2 * product(d.T, child)[0, 0] * sp.eye(3)
                - product(d, child.T)
                - product(child, d.T)
            )
    return mass, h, K


def _point_inertia(m, r: sp.Matrix) -> sp.Matrix:
    """``m ((r . r) I - r r^T)``: a point mass's rotational inertia about the origin."""
    return m * (product(r.T, r)[0, 0] * sp.eye(3) - product(r, r.T))


def _rotated_inertia(chain: rot.Chain, K: sp.Matrix) -> sp.Matrix:
    """``R K R^T`` of a symmetric K, nothing expanded; symmetric by construction (the lower
    triangle mirrored)."""
    RK = sp.Matrix.hstack(*[rot.rotate_nested(chain, K[:, c]) for c in range(3)])
    RKRt = sp.Matrix.hstack(*[rot.rotate_nested(chain, RK[r, :].T) for r in range(3)])
    return sp.Matrix(3, 3, lambda i, j: RKRt[max(i, j), min(i, j)])
