"""Symbolic derivation of an aerial manipulator's model from its robot description (SymPy).

Stages, each a module, data flowing one way:
``symbols`` (names -> SymPy symbols) -> ``rotations`` (chains of axis-angle rotations) ->
``kinematics`` (positions, xi, T, T_dot, J; eqs. 3-8) -> ``dynamics`` (energies, Mbar, Cbar,
gbar; eqs. 10-33; the nested forms of Mbar and Cbar q_dot in ``composite`` and
``newton_euler``) -> ``reference_model`` (M, C, g; eqs. 35-50) -> ``model`` (all of it, bundled).
``simplify`` and ``calculus`` serve them all.
"""

from .model import RobotModel, derive_model

__all__ = ["RobotModel", "derive_model"]
