"""Kinematics: link orientations, mass positions, xi(q), T(q), T_dot(q, mu), J(q) (eqs. 3-8).

Link 0 is the platform, turned by the yaw psi about the world z axis at p_u = (x, y, z); link i
is turned by joint i about its axis by the angle ``q_i + zero_angle_i``; the axis is given in the
joint frame, the frame of link i - 1 turned by the joint's fixed ``rpy`` (``Rz(y) Ry(p) Rx(r)``,
URDF's convention): ``R_i = R_{i-1} R_rpy_i Rot(a_i, q_i + zero_i)``.
``o_0 = p_u``, ``o_1 = o_0 + R_0 mount``, ``o_{i+1} = o_i + R_i next_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from amgen.model.description import RobotDescription

from . import rotations as rot
from .calculus import derivative, product
from .symbols import ModelSymbols, term_expr, vector_expr

Z_AXIS = (sp.Integer(0), sp.Integer(0), sp.Integer(1))
Y_AXIS = (sp.Integer(0), sp.Integer(1), sp.Integer(0))
X_AXIS = (sp.Integer(1), sp.Integer(0), sp.Integer(0))


@dataclass(frozen=True)
class PointMass:
    name: str  # parameter name of the mass
    link: int  # 0 = platform, i = link moved by joint i
    offset: sp.Matrix  # position in the link frame, relative to the link's joint origin


@dataclass(frozen=True)
class RigidBodyInertia:
    """The rotational part of a rigid body: its tensor about the centre of mass, link frame."""

    link: int
    tensor: sp.Matrix  # symmetric 3x3, entries in the parameters


@dataclass(frozen=True)
class Kinematics:
    chains: tuple[rot.Chain, ...]  # world orientation of links 0..n_a
    axes: tuple[tuple, ...]  # unit axis of psi (world z) and of each joint (joint frame)
    offsets: tuple[sp.Matrix, ...]  # d_0 = mount, d_i = next_i (i < n_a)
    masses: tuple[PointMass, ...]  # platform mass first, then one per link, then body masses
    end_effector: PointMass
    groups: tuple[
        int, ...
    ]  # for each rotation (psi, joints): last link turning about the same axis
    frames: tuple[rot.Chain, ...] = ()  # world orientation of each joint frame (psi: the world)
    bodies: tuple[RigidBodyInertia, ...] = ()

    def parent_chain(self, j: int) -> rot.Chain:
        """Orientation of the frame in which rotation j's axis is given (psi: the world)."""
        return self.frames[j]

    def vector_to(self, j: int, point: PointMass, frame: rot.Chain) -> sp.Matrix:
        """``point - o_j`` expressed in ``frame``, for a point on link ``point.link >= j``."""
        terms = [(self.chains[k], self.offsets[k]) for k in range(j, point.link)]
        terms.append((self.chains[point.link], point.offset))
        return offset_sum(frame, terms)

    def position(self, point: PointMass, p_u: sp.Matrix) -> sp.Matrix:
        """World position of a point (eqs. 6-8)."""
        if point.link == 0 and rot.is_zero(point.offset):
            return p_u
        return p_u + self.vector_to(0, point, ())

    def axis_in(self, j: int, frame: rot.Chain) -> sp.Matrix:
        return rot.rotate(rot.relative(frame, self.parent_chain(j)), sp.Matrix(self.axes[j]))

    def column(self, j: int, point: PointMass, frame: rot.Chain) -> sp.Matrix:
        """Velocity of ``point`` per unit rate of rotation j, in ``frame``: a_j x (p - o_j)."""
        return self.axis_in(j, frame).cross(self.vector_to(j, point, frame))

    def group_frame(self, j: int) -> rot.Chain:
        """The frame at the end of rotation j's group of parallel axes (angles there are
        relative)."""
        return self.chains[self.groups[j]]


def _strip_invariant(chain: rot.Chain, v: sp.Matrix) -> rot.Chain:
    """Drop trailing factors whose axis is parallel to v (they leave v unchanged)."""
    while chain and rot.leaves_unchanged(chain[-1], v):
        chain = chain[:-1]
    return chain


def offset_sum(frame: rot.Chain, terms) -> sp.Matrix:
    """``sum R(frame)^T R(chain) v`` over ``(chain, v)`` terms, with shared rotations factored out.

    Terms whose relative orientation starts with the same factor are summed inside that factor's
    frame and rotated once, e.g. ``Rz(psi+q1) (Ry(q2) a + Ry(q2+q3) b)`` instead of two products.
    """
    groups: dict = {}
    total = sp.zeros(3, 1)
    for chain, v in terms:
        if rot.is_zero(v):
            continue
        relative = _strip_invariant(rot.relative(frame, chain), v)
        if not relative:
            total += v
            continue
        groups.setdefault(relative[0], []).append((relative, v))
    for first, members in groups.items():
        inner = offset_sum((), [(rel[1:], v) for rel, v in members])
        total += rot.rotate((first,), inner)
    return total


def fixed_rotation(rpy, syms: ModelSymbols) -> rot.Chain:
    """The chain ``Rz(yaw) Ry(pitch) Rx(roll)`` of a joint's fixed ``rpy`` (URDF's convention).

    Every angle is exact (a rational number of rad, or a rational multiple of pi), so that
    the identities of its sine and cosine hold exactly (``sin^2 + cos^2 = 1``); zero angles leave
    no factor at all.
    """
    chain = []
    for axis, term in ((Z_AXIS, rpy[2]), (Y_AXIS, rpy[1]), (X_AXIS, rpy[0])):
        angle = term_expr(term, syms)
        if angle != 0:
            chain.append(rot.Factor(axis, angle))
    return rot.compose(tuple(chain))


def kinematics(desc: RobotDescription, syms: ModelSymbols) -> Kinematics:
    psi, angles = syms.q[3], syms.q[4:]
    chains = [(rot.Factor(Z_AXIS, psi),)]
    frames: list[rot.Chain] = [()]
    axes = [Z_AXIS]
    in_parent = [Z_AXIS]  # each rotation's axis in the frame of the link it is mounted on
    for joint, q in zip(desc.joints, angles):
        axis = rot.unit_axis(joint.axis)
        axes.append(axis)
        fixed = fixed_rotation(joint.rpy, syms)
        in_parent.append(tuple(rot.rotate(fixed, sp.Matrix(axis))))
        frames.append(rot.compose(chains[-1], fixed))
        angle = q + term_expr(joint.zero_angle, syms)
        chains.append(rot.compose(frames[-1], (rot.Factor(axis, angle),)))
    offsets = [vector_expr(desc.mount, syms)] + [
        vector_expr(j.next, syms) for j in desc.joints[:-1]
    ]
    masses = [PointMass(desc.base_mass, 0, sp.zeros(3, 1))] if desc.base_mass else []
    masses += [
        PointMass(j.mass, i + 1, vector_expr(j.mass_offset, syms))
        for i, j in enumerate(desc.joints)
        if j.mass
    ]
    bodies = []
    for link, body in desc.bodies():
        masses.append(PointMass(body.mass, link, vector_expr(body.com, syms)))
        xx, yy, zz, xy, xz, yz = (term_expr(t, syms) for t in body.inertia)
        bodies.append(RigidBodyInertia(link, sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])))
    ee = PointMass("end_effector", len(desc.joints), vector_expr(desc.end_effector, syms))
    return Kinematics(
        tuple(chains),
        tuple(axes),
        tuple(offsets),
        tuple(masses),
        ee,
        _groups(axes, in_parent),
        tuple(frames),
        tuple(bodies),
    )


def _groups(axes, in_parent) -> tuple[int, ...]:
    """Index of the last rotation in each rotation's run of parallel consecutive axes.

    Rotation j + 1's axis, seen in the frame of link j (``in_parent``), is compared with axis j
    (which link j's own rotation leaves unchanged).
    """

    def parallel(a, b):
        return a == b or a == tuple(-c for c in b)

    ends = list(range(len(axes)))
    for j in reversed(range(len(axes) - 1)):
        if parallel(axes[j], in_parent[j + 1]):
            ends[j] = ends[j + 1]
    return tuple(ends)


# --------------------------------------------------------------------------------------------
# Task space and velocity transform


def task_pose(desc: RobotDescription, syms: ModelSymbols, kin: Kinematics) -> sp.Matrix:
    """xi(q) = [end-effector position; planar orientation xi_o] (eq. 5 integrated)."""
    p_u = sp.Matrix(syms.q[:3])
    names = desc.coordinates
    xi_o = sum(
        (
            sp.Rational(c.numerator, c.denominator) * syms.q[names.index(n)]
            for n, c in desc.orientation
        ),
        sp.Integer(0),
    )
    return kin.position(kin.end_effector, p_u).col_join(sp.Matrix([xi_o]))


def velocity_transform(syms: ModelSymbols) -> sp.Matrix:
    """T(q) with q_dot = T(q) mu (eq. 4): body-frame platform velocities to world rates."""
    n = len(syms.q)
    c, s = sp.cos(syms.q[3]), sp.sin(syms.q[3])
    T = sp.eye(n)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    return T


def time_derivative(expr: sp.Matrix, syms: ModelSymbols, qdot) -> sp.Matrix:
    """d/dt of an expression in q along q_dot = ``qdot`` (a vector of expressions)."""
    return sum(
        (expr.diff(qi) * qd for qi, qd in zip(syms.q, qdot) if qd != 0), sp.zeros(*expr.shape)
    )


def task_jacobian(xi: sp.Matrix, T: sp.Matrix, syms: ModelSymbols) -> sp.Matrix:
    """J(q) = d xi / dq * T(q) (eqs. 3-4), so that xi_dot = J mu (``derive/calculus.py``'s
    derivatives and product: SymPy's ``jacobian`` and ``*`` build the same expressions, asking
    the assumptions about every intermediate one)."""
    memos: dict = {x: {} for x in syms.q}
    d_xi = sp.Matrix([[derivative(e, x, memos[x]) for x in syms.q] for e in xi])
    return product(d_xi, T)
