"""Rotations as chains of axis-angle factors, kept in a form that stays small symbolically.

A link orientation is a product of elementary rotations ``R(a_1, theta_1) R(a_2, theta_2) ...``.
Consecutive factors about parallel axes merge into one factor with the summed angle
(``Rz(psi) Rz(q1) = Rz(psi + q1)``), and a factor whose angle cancels disappears. Relative
orientations (``inverse(F) * G``) therefore contain only the angles between the two frames, which is
what keeps the mass matrix free of ``sin^2 + cos^2`` patterns without calling ``simplify``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from .calculus import product


@dataclass(frozen=True)
class Factor:
    axis: tuple  # unit vector, exact SymPy numbers
    angle: sp.Expr


Chain = tuple[Factor, ...]


def unit_axis(direction) -> tuple:
    """Exact unit vector along ``direction`` (a sequence of numbers)."""
    v = sp.Matrix([sp.nsimplify(c) for c in direction])
    return tuple(sp.nsimplify(c / v.norm()) for c in v)


def _merge(chain: list[Factor], factor: Factor) -> None:
    """Append ``factor`` to ``chain``, merging it with the last factor about a parallel axis."""
    if chain:
        last = chain[-1]
        sign = (
            1
            if factor.axis == last.axis
            else -1
            if factor.axis == tuple(-c for c in last.axis)
            else 0
        )
        if sign:
            chain.pop()
            angle = last.angle + sign * factor.angle
            if angle != 0:
                chain.append(Factor(last.axis, angle))
            return
    if factor.angle != 0:
        chain.append(factor)


def compose(*chains: Chain) -> Chain:
    """The product of several chains, merged."""
    out: list[Factor] = []
    for chain in chains:
        for factor in chain:
            _merge(out, factor)
    return tuple(out)


def inverse(chain: Chain) -> Chain:
    return tuple(Factor(f.axis, -f.angle) for f in reversed(chain))


def relative(frame: Chain, chain: Chain) -> Chain:
    """``frame^T * chain``: the orientation of ``chain`` seen from ``frame``."""
    return compose(inverse(frame), chain)


def is_zero(v) -> bool:
    """Whether every entry of ``v`` (SymPy numbers and expressions) is a zero number (``0``,
    ``0.0``). SymPy's ``is_zero_matrix`` asks the assumptions about each entry (``is_zero``), a
    walk of its tree, 1-2% of ``amgen generate``'s CPU in the kinematics. The vectors asked
    about here are built exactly (and expanded, for :func:`leaves_unchanged`); one whose zero
    only an expansion would show counts as nonzero, and the rotation it would have skipped is
    applied: the same vector, exactly."""
    return all(e.is_Number and e.is_zero for e in v)


def leaves_unchanged(f: Factor, v) -> bool:
    """Whether rotating ``v`` by ``f`` leaves it as it is: ``v`` parallel to the axis (``a x
    v``, expanded, is zero)."""
    return is_zero(sp.expand(e) for e in sp.Matrix(f.axis).cross(sp.Matrix(v)))


@functools.cache
def factor_matrix(f: Factor) -> sp.ImmutableMatrix:
    """Rodrigues' formula ``R = cI + s[a]x + (1 - c) a a^T``; exact zeros for coordinate axes."""
    a = sp.Matrix(f.axis)
    c, s = sp.cos(f.angle), sp.sin(f.angle)
    skew = sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return sp.ImmutableMatrix((c * sp.eye(3) + s * skew + (1 - c) * a * a.T).applyfunc(sp.expand))


def rotate(chain: Chain, v: sp.Matrix) -> sp.Matrix:
    """``R(chain) * v``, applying factors right to left and skipping those that leave v
    unchanged. The kinematics rotates the same vectors through the same chains many times
    (each mass for each pair of rotations): each product is formed once."""
    return sp.Matrix(_rotated(chain, tuple(v)))


@functools.cache
def _rotated(chain: Chain, entries: tuple) -> tuple:
    v = sp.Matrix(entries)
    for f in reversed(chain):
        if is_zero(v) or leaves_unchanged(f, v):
            continue
        v = factor_matrix(f) * v
    return tuple(v)


def rotate_nested(chain: Chain, v: sp.Matrix) -> sp.Matrix:
    """``R(chain) v`` for a vector of nested expressions (the Newton-Euler pass's, the composite
    bodies'): the factors
    applied right to left, nothing expanded and nothing cached. :func:`rotate`'s test for a
    factor that leaves v unchanged expands, which is cheap for the kinematics' vectors only;
    here a factor about a coordinate axis is skipped when v has nothing off that axis."""
    for f in reversed(chain):
        off_axis = [k for k in range(3) if f.axis[k] == 0]
        if len(off_axis) == 2 and all(v[k] == 0 for k in off_axis):
            continue
        v = product(factor_matrix(f), v)
    return v
