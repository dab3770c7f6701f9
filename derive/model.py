"""Everything derived for one robot, bundled: the input of code generation and verification."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from amgen import limits, memory
from amgen.collector import symbolic_work
from amgen.errors import DerivationTooLarge
from amgen.model.description import RobotDescription, load_description

from .dynamics import JointSpaceDynamics, joint_space_dynamics
from .kinematics import (
    Kinematics,
    kinematics,
    task_jacobian,
    task_pose,
    time_derivative,
    velocity_transform,
)
from .reference_model import ReferenceVelocityModel, reference_velocity_model
from .regressor import Regressor, regressor_and
from .symbols import ModelSymbols, model_symbols


@dataclass(frozen=True)
class RobotModel:
    description: RobotDescription
    symbols: ModelSymbols
    kinematics: Kinematics
    positions: dict[str, sp.Matrix]  # world position of every point mass and the end-effector
    xi: sp.Matrix  # task pose (m x 1)
    T: sp.Matrix  # q_dot = T(q) mu (eq. 4)
    T_dot: sp.Matrix  # dT/dt along q_dot = T mu (eq. 34)
    J: sp.Matrix  # xi_dot = J(q) mu (eqs. 3-5)
    dynamics: JointSpaceDynamics  # Mbar, Cbar, gbar (eqs. 24-33)
    reference: ReferenceVelocityModel  # M, C, g (eqs. 46-50)
    regressor: Regressor  # mu_ref = Y(q, mu, mu_dot) theta (eqs. 51-53)

    @property
    def name(self) -> str:
        return self.description.name


@symbolic_work()
def derive_model(desc: RobotDescription | str | None = None, workers: int = 1) -> RobotModel:
    """Derive every quantity of a robot (a description, a bundled name or a path); Mbar's
    entries, the Christoffel symbols, the conversion of Mbar and gbar into the regressor's ring
    and the regressor's rows in ``workers`` processes (the same result)."""
    if not isinstance(desc, RobotDescription):
        desc = load_description(desc)
    limits.polynomial_terms()  # a bad $AMGEN_MAX_POLYNOMIAL_TERMS: an error before any work
    try:
        with memory.budget():
            return _derived(desc, workers)
    except DerivationTooLarge as error:
        raise DerivationTooLarge(
            f"{desc.path}: robot {desc.name!r}: its derivation is too large: {error}. Angles "
            "close to but not exactly multiples of pi/2 and tiny products of inertia make every "
            "term after them a sum: import the URDF with snapping (without --no-snap, with a wider "
            "--angle-tolerance where its warnings propose one) or round such values in the "
            "description. A larger robot may need more: raise the limit "
            "named (a polynomial term takes about 0.6-1.3 kB of memory)"
        ) from None


def _derived(desc: RobotDescription, workers: int) -> RobotModel:
    syms = model_symbols(desc)
    kin = kinematics(desc, syms)
    p_u = sp.Matrix(syms.q[:3])
    positions = {m.name: kin.position(m, p_u) for m in kin.masses + (kin.end_effector,)}
    xi = task_pose(desc, syms, kin)
    T = velocity_transform(syms)
    T_dot = time_derivative(T, syms, T * sp.Matrix(syms.mu))
    dyn = joint_space_dynamics(desc, syms, kin, workers)
    # its canonical form expands the rows: from the expanded Mbar, not dyn.Mbar, which may be the
    # nested composite-rigid-body form; the reference model and J formed while its workers compute
    reg, (ref, J) = regressor_and(
        syms,
        dyn.Mbar_expanded,
        dyn.gbar,
        T_dot,
        workers,
        lambda: (reference_velocity_model(syms, dyn, T, T_dot), task_jacobian(xi, T, syms)),
    )
    return RobotModel(
        description=desc,
        symbols=syms,
        kinematics=kin,
        positions=positions,
        xi=xi,
        T=T,
        T_dot=T_dot,
        J=J,
        dynamics=dyn,
        reference=ref,
        regressor=reg,
    )
