"""Symbolic derivation of an aerial manipulator's model from its robot description (SymPy).

Stages, each a module, data flowing one way:
``symbols`` (names -> SymPy symbols) -> ``rotations`` (chains of axis-angle rotations) ->
``kinematics`` (positions, xi, T, T_dot, J; eqs. 3-8) -> ``dynamics`` (energies, Mbar, Cbar,
gbar; eqs. 10-33) -> ``reference_model`` (M, C, g; eqs. 35-50) -> ``model`` (all of it, bundled).
"""

from .model import RobotModel, derive_model

__all__ = ["RobotModel", "derive_model"]
