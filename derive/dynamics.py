"""Joint-space dynamics by Euler-Lagrange: K, U, Mbar(q), Cbar(q, q_dot), gbar(q) (eqs. 10-33).

``tau = Mbar(q) q_ddot + Cbar(q, q_dot) q_dot + gbar(q)`` (eq. 31) with

* ``K = 1/2 q_dot^T Mbar q_dot``, ``Mbar = sum_i m_i Jv_i^T Jv_i + sum_i I_i Jw_i^T Jw_i`` over the
  point masses and the links' rotations about their own joint axes (the paper's simplified
  rotational energy ``1/2 I_i (omega_i . a_i)^2``, eqs. 11-24), plus, for rigid bodies, their
  mass at the centre of mass and ``1/2 omega^T R I R^T omega`` with the link's full angular
  velocity (the platform's: its yaw rate only, Remark 1);
* ``U = g0 * sum_i m_i z_i`` (eq. 25) and ``gbar = dU/dq`` (the sign that makes eq. 31 hold;
  eq. 33 prints ``-dU/dq``);
* ``Cbar`` from the Christoffel symbols of Mbar, so that ``Mbar_dot - 2 Cbar`` is skew-symmetric.

Each Christoffel symbol (a function of q and the parameters) is simplified on its own; Cbar and
Cbar q_dot are then sums of those times the velocities, a form that is cheap for short arms.
Its size grows with the product of the chain's rotations, expanded. So Cbar q_dot is also formed
by a recursive Newton-Euler pass, nothing expanded (:func:`recursive_forces`), and the cheaper of
the two forms is kept (:func:`cheaper_nested`): the Christoffel form for the paper robot, the
recursive one for arm4dof, hextilt and long chain arms. Cbar likewise: the Christoffel matrix is
also half the velocity Jacobian of the recursive forces (:func:`coriolis_matrix_of_forces`),
nested as they are, which long chain arms take (:func:`cheaper_nested`: from 4 joints when
every joint moves mass). And Mbar: the expanded form (:func:`mass_matrix`) gives the
Christoffel symbols, the energy and the regressor's rows (:mod:`derive.regressor`); the code gets
either it or the composite-rigid-body form (:mod:`derive.composite`), which only long chain arms
(7 joints) take. Simplifying the Christoffel symbols was most of a real 7-joint arm's
derivation, for forms its code never took: the recursive ones are formed first, and where they
would win against any Christoffel form of a size measured relative to Mbar
(:func:`christoffel_form_loses`), the symbols stay unsimplified (icub's arm: 67.9 -> 14.9 s of
CPU in them, 107 -> 52 s for its derivation, the same code).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from amgen.model.description import RobotDescription
from amgen.parallel import forked_map

from .calculus import derivative, matrix_derivative, product
from .composite import composite_mass_matrix
from .kinematics import Kinematics
from .newton_euler import axial_inertia_forces, newton_euler_forces
from .simplify import (
    cheapest,
    check_held,
    cost_model,
    leaves,
    ring_derivative,
    ring_partials,
    ring_polynomial,
    shared_state_cost,
)
from .symbols import ModelSymbols


@dataclass(frozen=True)
class JointSpaceDynamics:
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    Mbar: sp.Matrix  # the cheaper of its two forms
    Mbar_expanded: sp.Matrix  # its expanded form, always: the regressor's input
    Cbar: sp.Matrix  # the Christoffel matrix, in the cheaper of its two forms
    Cbar_qdot: sp.Matrix  # Cbar(q, q_dot) q_dot, simplified as a vector
    gbar: sp.Matrix
    Cbar_expanded: sp.Matrix  # its Christoffel-symbol form, always (unsimplified where it loses)


def mass_matrix(
    desc: RobotDescription, syms: ModelSymbols, kin: Kinematics, workers: int = 1
) -> sp.Matrix:
    """Mbar(q) (eq. 24), block by block in the frames where each block is simplest.

    Translation-translation: ``(m_u + sum m_i) I``. Translation-rotation: the world-frame velocity
    columns ``dp_i/dq_j``. Rotation-rotation: dot products of the velocity columns of rotations j
    and k, both expressed in the frame at the end of j's group of parallel axes, where only
    relative angles appear, plus the link inertia terms. The entries of each rotation j (its
    column of the translation block, its row of the rotation block) are formed in ``workers``
    processes (:func:`amgen.parallel.forked_map`; the same result).
    """
    n = len(syms.q)
    p_u = sp.Matrix(syms.q[:3])
    state = frozenset(syms.state())
    mass = {m.name: syms.parameter(m.name) for m in kin.masses}
    positions = {m.name: kin.position(m, p_u) for m in kin.masses}
    rotations = range(len(kin.chains))  # 0 = psi, i = joint i; coordinate index 3 + r
    link_rotations = inertia_rows(desc, syms, kin)
    column = _velocity_columns(kin)

    def entries_of(j: int) -> dict:
        entries = {}
        for t in range(3):
            entry = sum(
                (
                    mass[m.name] * derivative(positions[m.name][t], syms.q[3 + j])
                    for m in kin.masses
                    if m.link >= j
                ),
                sp.Integer(0),
            )
            entries[t, 3 + j] = cheapest(entry, state)
        frame = kin.group_frame(j)
        for k in rotations[j:]:
            entry = sum(
                (
                    mass[m.name] * column(j, i, frame).dot(column(k, i, frame))
                    for i, m in enumerate(kin.masses)
                    if m.link >= k and (m.link > 0 or not m.offset.is_zero_matrix)
                ),
                sp.Integer(0),
            )
            entry += sum(
                (inertia * row[j] * row[k] for inertia, row in link_rotations), sp.Integer(0)
            )
            entry += sum(
                (body_rotation(kin, body, j, k) for body in kin.bodies if body.link >= k),
                sp.Integer(0),
            )
            entries[3 + j, 3 + k] = cheapest(entry, state, pythagorean=True)
        return entries

    Mbar = sp.zeros(n, n)
    total = sum(mass.values(), sp.Integer(0))
    for t in range(3):
        Mbar[t, t] = total
    parts, _ = forked_map(entries_of, list(rotations), workers)
    for entries in parts:
        for (a, b), entry in entries.items():
            Mbar[a, b] = Mbar[b, a] = entry
    return Mbar


def _velocity_columns(kin: Kinematics):
    """``column(r, i, frame) = kin.column(r, kin.masses[i], frame)``, each formed once (every
    entry of a row of Mbar uses the same columns of its rotation j)."""
    columns: dict = {}

    def column(r: int, i: int, frame) -> sp.Matrix:
        if (r, i, frame) not in columns:
            columns[r, i, frame] = kin.column(r, kin.masses[i], frame)
        return columns[r, i, frame]

    return column


def body_rotation(kin: Kinematics, body, j: int, k: int) -> sp.Expr:
    """``w_j^T I w_k`` for a rigid body on a link moved by rotations j and k (eq. 24 with the full
    tensor): ``omega = sum_j w_j theta_j_dot`` in the link frame, with ``w_j`` rotation j's axis
    expressed there, so ``1/2 omega^T I omega`` gives these Mbar entries. The platform body
    (link 0) turns about z only (Remark 1): its single entry is ``I_zz``."""
    frame = kin.chains[body.link]
    w_j, w_k = kin.axis_in(j, frame), kin.axis_in(k, frame)
    return (w_j.T * body.tensor * w_k)[0, 0]


def inertia_rows(desc, syms, kin):
    """``(I_i, [a_j . a_i for each rotation j])``: omega_i . a_i = sum_j (a_j . a_i) theta_j_dot."""
    rows = []
    if desc.base_yaw_inertia is not None:
        rows.append(
            (
                syms.parameter(desc.base_yaw_inertia),
                [sp.Integer(1)] + [sp.Integer(0)] * len(desc.joints),
            )
        )
    for i, joint in enumerate(desc.joints, start=1):
        if joint.inertia is None:
            continue
        frame = kin.parent_chain(i)
        axis_i = sp.Matrix(kin.axes[i])
        row = [
            kin.axis_in(j, frame).dot(axis_i) if j <= i else sp.Integer(0)
            for j in range(len(kin.chains))
        ]
        rows.append((syms.parameter(joint.inertia), row))
    return rows


def kinetic_energy(Mbar: sp.Matrix, qdot) -> sp.Expr:
    v = sp.Matrix(qdot)
    return product(product(v.T, Mbar), v)[0, 0] / 2


def potential_energy(desc: RobotDescription, syms: ModelSymbols, kin: Kinematics) -> sp.Expr:
    """U = g0 * sum m_i z_i over the platform and the link masses (eq. 25)."""
    p_u = sp.Matrix(syms.q[:3])
    g0 = syms.parameter(desc.gravity)
    return g0 * sum(
        (syms.parameter(m.name) * kin.position(m, p_u)[2] for m in kin.masses), sp.Integer(0)
    )


def gravity_vector(U: sp.Expr, syms: ModelSymbols) -> sp.Matrix:
    """gbar(q) = dU/dq (eq. 33 up to its sign typo)."""
    state = frozenset(syms.state())
    return sp.Matrix([cheapest(derivative(U, qi), state) for qi in syms.q])


def christoffel_symbols(Mbar: sp.Matrix, syms: ModelSymbols, workers: int = 1) -> dict:
    """Christoffel symbols of the first kind, ``c[k, i, j] = c[k, j, i]`` for ``i <= j``:

    ``c_kij = 1/2 (dMbar_kj/dq_i + dMbar_ki/dq_j - dMbar_ij/dq_k)``. Only the nonzero ones.
    Each k's symbols are simplified on their own, in ``workers`` processes
    (:func:`amgen.parallel.forked_map`; the same result).
    """
    return christoffel_symbols_and(Mbar, syms, workers)[0]


def christoffel_symbols_and(
    Mbar: sp.Matrix,
    syms: ModelSymbols,
    workers: int = 1,
    meanwhile: Callable | None = None,
    simplified: bool = True,
) -> tuple[dict, object]:
    """``(christoffel_symbols(Mbar, syms, workers), meanwhile())``: ``meanwhile`` (if given)
    runs in this process while the workers form the symbols. ``simplified=False``: each symbol
    as its tree of Mbar's derivatives, kept where its polynomial is not zero (the same symbols,
    unsimplified: for a form that only tests evaluate)."""
    n = len(syms.q)
    dM = [matrix_derivative(Mbar, qi) for qi in syms.q]
    state = frozenset(syms.state())
    costs = cost_model(state)  # the symbols share the derivatives' subtrees
    d = _ring_derivatives(Mbar, syms.q)

    def of(k: int) -> dict:
        symbols, memo = {}, {}
        for i in range(n):
            for j in range(i, n):
                c = (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) / 2
                if c != 0:
                    total = d(i, k, j, memo) + d(j, k, i, memo) - d(k, i, j, memo)
                    check_held([total], f"the Christoffel symbol {k}, {i}, {j}")
                    if not simplified:
                        if total:
                            symbols[k, i, j] = c
                        continue
                    polynomial = total * total.ring.domain.convert(sp.Rational(1, 2))
                    symbols[k, i, j] = cheapest(c, state, costs=costs, polynomial=polynomial)
        return symbols

    rows, here = forked_map(of, range(n), workers, meanwhile)
    return {key: value for row in rows for key, value in row.items()}, here


def _ring_derivatives(Mbar: sp.Matrix, q):
    """``d(i, a, b, memo)``: ``dMbar_ab / dq_i`` in a polynomial ring over Mbar's leaves and the
    sines and cosines they differentiate to (sorted as :func:`.simplify.leaves` sorts them),
    each entry converted once, each derivative formed term by term
    (:func:`.simplify.ring_derivative`) once per ``memo`` (one per row of symbols: all the
    derivatives at once held 200 MB more for xarm7). The Christoffel symbols' collected forms
    come from these polynomials: expanding each symbol's tree (sums of derivatives of products)
    took 7.5 of xarm7's 24 s of Christoffel symbols (CPU under the profiler; 14.0 -> 9.7 s of
    CPU with this and one :func:`.simplify.cost_model` for all the symbols, 2026-12-24)."""
    entries = list(Mbar)
    found = set().union(*(leaves(e) for e in entries))
    angles = {f.args[0] for f in found if isinstance(f, (sp.sin, sp.cos))}
    pairs = {f(a) for a in angles for f in (sp.sin, sp.cos)}
    gens = sorted(found | pairs, key=sp.default_sort_key)
    floats = any(e.has(sp.Float) for e in entries)
    polys: dict = {}
    partials: dict = {}

    def d(i: int, a: int, b: int, memo: dict):
        a, b = min(a, b), max(a, b)  # Mbar is symmetric
        if (i, a, b) not in memo:
            if (a, b) not in polys:
                polys[a, b] = ring_polynomial(Mbar[a, b], gens, floats)
            if i not in partials:
                partials[i] = ring_partials(polys[a, b].ring, q[i])
            memo[i, a, b] = ring_derivative(polys[a, b], partials[i])
        return memo[i, a, b]

    return d


def _christoffel(c: dict, k: int, i: int, j: int):
    return c.get((k, min(i, j), max(i, j)), sp.Integer(0))


def coriolis_matrix(c: dict, n: int, qdot) -> sp.Matrix:
    """Cbar(q, q_dot) with ``Cbar_kj = sum_i c_kij q_dot_i`` (eq. 32, Christoffel form), so that
    ``Mbar_dot - 2 Cbar`` is skew-symmetric."""
    return sp.Matrix(
        n, n, lambda k, j: sp.Add(*[_christoffel(c, k, i, j) * qdot[i] for i in range(n)])
    )


def coriolis_matrix_of_forces(forces: sp.Matrix, qdot) -> sp.Matrix:
    """The Christoffel matrix Cbar from any form of Cbar q_dot: ``Cbar_kj = 1/2 d(Cbar q_dot)_k /
    d q_dot_j``, since ``(Cbar q_dot)_k = sum_ij c_kij q_dot_i q_dot_j`` with ``c_kij = c_kji``
    (the derivative is ``sum_i (c_kij + c_kji) q_dot_i = 2 Cbar_kj``). Of the recursive forces,
    the derivative keeps their nesting (each shared subtree differentiated once per q_dot_j)."""
    n = len(qdot)
    memos = [{} for _ in range(n)]
    return sp.Matrix(n, n, lambda k, j: derivative(forces[k], qdot[j], memos[j]) / 2)


def coriolis_forces(c: dict, n: int, qdot) -> sp.Matrix:
    """Cbar(q, q_dot) q_dot as the quadratic form ``sum_i c_kii q_dot_i^2 + 2 sum_{i<j} c_kij
    q_dot_i q_dot_j``."""

    def entry(k):
        return sp.Add(
            *[
                (1 if i == j else 2) * value * qdot[i] * qdot[j]
                for (kk, i, j), value in c.items()
                if kk == k
            ]
        )

    return sp.Matrix([entry(k) for k in range(n)])


def recursive_forces(desc: RobotDescription, syms: ModelSymbols, kin: Kinematics) -> sp.Matrix:
    """Cbar q_dot without expanding anything: the recursive Newton-Euler pass over the point
    masses and rigid bodies, plus the links' axial inertias (:mod:`derive.newton_euler`)."""
    rows = inertia_rows(desc, syms, kin)
    return newton_euler_forces(kin, syms) + axial_inertia_forces(rows, syms)


NESTED_MARGIN = 0.7


def cheaper_nested(expanded: sp.Matrix, nested: sp.Matrix, state: frozenset) -> sp.Matrix:
    """The nested (recursive) form of a matrix if its operations on the state, each distinct
    subexpression counted once as the CSE will share it (:func:`shared_state_cost`), are below
    ``NESTED_MARGIN`` times the expanded form's; else the expanded form.

    The margin: the CSE finds more in the expanded sums (monomials common to several entries,
    and to other outputs in the fused functions) than this count sees. Measured (count ratio:
    generated ops, nested against expanded):

    * Cbar q_dot, recursive Newton-Euler against Christoffel (``fused_terms`` /
      ``joint_space_terms``): paper 0.73: 232 / 155 against 229 / 137; hexacopter-flight 0.75
      and a 3-joint chain 0.76: within 8 % either way; a 2-joint chain 0.64: 121 / 66 against
      128 / 66; arm4dof 0.47: 593 / 494 against 755 / 660; a 5-joint chain 0.30: 744 / 624
      against 1175 / 1043.
    * Cbar, half the velocity Jacobian of the recursive forces against the Christoffel matrix
      (``coriolis_matrix_bar``): paper 1.76, arm4dof 1.41, hextilt 1.96 (Christoffel kept);
      chain arms of 4, 5 and 6 joints whose every joint moves mass 0.54, 0.34, 0.19: 1049 /
      1467, 1759 / 3375, 2729 / 7596 (7 joints: 3945 / 13563); issue #11's 7-joint arm 2259 /
      3899 (its shorter arms keep the Christoffel matrix).
    * Mbar, composite-rigid-body against expanded (``mass_matrix_bar``): paper 1.9: 74 against
      42; arm4dof 0.96: 187 / 181; hextilt 0.99: 307 / 253; a 5-joint chain 0.88: 250 / 265; a
      6-joint chain 0.92: 279 / 257; a 7-joint chain 0.43: 539 / 885 (its ``fused_terms``
      1456 against 1760)."""
    costs = [shared_state_cost(list(m), state) for m in (expanded, nested)]
    return nested if costs[1] < NESTED_MARGIN * costs[0] else expanded


CHRISTOFFEL_OVER_MBAR = 2.0


def christoffel_form_loses(Mbar: sp.Matrix, nested: tuple, state: frozenset) -> bool:
    """Whether both nested forms (Cbar q_dot and Cbar, recursive) would be taken by
    :func:`cheaper_nested` even against Christoffel forms of only ``CHRISTOFFEL_OVER_MBAR``
    times Mbar's operations (its expanded form, :func:`shared_state_cost`): then simplifying the
    symbols, most of their cost, is skipped.

    The Christoffel forms of Cbar q_dot and Cbar are 2.49-7.56 times Mbar in the 16 robots
    measured (2026-12-25): the bundled five 2.49-4.39, the ``yx`` 7-joint chain arm 7.1-7.2,
    and real arms of 3-7 joints 2.61-7.56 (finger_edu, go2, allegro, kinova, so101, talos, panda,
    xarm7, baxter, pr2). Where the test passes, each of them takes the nested forms with the
    symbols simplified too: the same code (``tests/test_coriolis_forms.py``). A robot whose ratio
    were below 2 could take a nested form where the Christoffel form would have had fewer
    operations (the same values)."""
    floor = NESTED_MARGIN * CHRISTOFFEL_OVER_MBAR * shared_state_cost(list(Mbar), state)
    return all(shared_state_cost(list(m), state) < floor for m in nested)


def structural_zeros(nested: sp.Matrix, expanded: sp.Matrix) -> sp.Matrix:
    """``nested`` with a zero wherever ``expanded``, the same function, is identically zero
    (the nested form may not show it: the forward dynamics' solve relies on the zeros)."""
    return sp.Matrix(
        nested.rows, nested.cols, lambda i, j: 0 if expanded[i, j] == 0 else nested[i, j]
    )


def joint_space_dynamics(desc, syms, kin, workers: int = 1) -> JointSpaceDynamics:
    """Mbar, Cbar, gbar (eqs. 26-33) in their cheapest forms, the expanded ones beside them; what
    does not need the Christoffel symbols (the composite mass matrix, gbar) is formed in this
    process while the workers form them. The recursive forces and their Cbar come first: where
    they win by the margin of :func:`christoffel_form_loses`, the symbols are not simplified."""
    Mbar = mass_matrix(desc, syms, kin, workers)
    U = potential_energy(desc, syms, kin)
    state = frozenset(syms.state())
    recursive = recursive_forces(desc, syms, kin)
    of_forces = coriolis_matrix_of_forces(recursive, syms.qdot)
    simplified = not christoffel_form_loses(Mbar, (recursive, of_forces), state)

    def meanwhile() -> tuple:
        composite = composite_mass_matrix(syms, kin, inertia_rows(desc, syms, kin))
        nested_Mbar = cheaper_nested(Mbar, structural_zeros(composite, Mbar), state)
        return nested_Mbar, gravity_vector(U, syms)

    c, (nested_Mbar, gbar) = christoffel_symbols_and(Mbar, syms, workers, meanwhile, simplified)
    n = len(syms.q)
    christoffel = coriolis_forces(c, n, syms.qdot)
    Cbar = coriolis_matrix(c, n, syms.qdot)
    nested_Cbar = structural_zeros(of_forces, Cbar)
    if simplified:
        Cbar_cheaper = cheaper_nested(Cbar, nested_Cbar, state)
        Cbar_qdot = cheaper_nested(christoffel, recursive, state)
    else:
        Cbar_cheaper, Cbar_qdot = nested_Cbar, recursive
    return JointSpaceDynamics(
        kinetic_energy=kinetic_energy(Mbar, syms.qdot),
        potential_energy=U,
        Mbar=nested_Mbar,
        Mbar_expanded=Mbar,
        Cbar=Cbar_cheaper,
        Cbar_qdot=Cbar_qdot,
        gbar=gbar,
        Cbar_expanded=Cbar,
    )
