"""The generated API: which functions exist, their inputs, outputs and paper equations.

Every backend (C, Python, C++) emits exactly these functions, in this order, with these names.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from amgen.derive import RobotModel


@dataclass(frozen=True)
class Output:
    name: str  # argument / variable name in the generated code
    matrix: sp.Matrix
    doc: str

    @property
    def shape(self) -> tuple[int, int]:
        return self.matrix.shape

    @property
    def is_vector(self) -> bool:
        return self.matrix.shape[1] == 1


@dataclass(frozen=True)
class FunctionSpec:
    name: str
    summary: str
    equations: str  # paper equation numbers
    inputs: tuple[str, ...]  # from "q", "mu", "qdot", "mu_dot" (arrays of the generated code)
    outputs: tuple[Output, ...]


def function_specs(model: RobotModel) -> tuple[FunctionSpec, ...]:
    dyn, ref = model.dynamics, model.reference
    T_mu = model.T * sp.Matrix(model.symbols.mu)
    return (
        FunctionSpec("task_pose", "end-effector pose xi = [position; planar orientation]", "5-8",
                     ("q",), (Output("xi", model.xi, "task pose"),)),
        FunctionSpec("task_jacobian", "task Jacobian J with xi_dot = J(q) mu", "3-5",
                     ("q",), (Output("J", model.J, "Jacobian, row-major"),)),
        FunctionSpec("velocity_transform", "T with q_dot = T(q) mu", "4",
                     ("q",), (Output("T", model.T, "velocity transform, row-major"),)),
        FunctionSpec("velocity_transform_dot", "time derivative of T along q_dot = T mu", "34",
                     ("q", "mu"), (Output("T_dot", model.T_dot, "row-major"),)),
        FunctionSpec("coordinate_rates", "q_dot = T(q) mu", "4",
                     ("q", "mu"), (Output("q_dot", T_mu, "rates of the generalized coordinates"),)),
        FunctionSpec("mass_matrix_bar", "joint-space inertia matrix Mbar", "24, 31",
                     ("q",), (Output("Mbar", dyn.Mbar, "symmetric, row-major"),)),
        FunctionSpec("coriolis_matrix_bar", "joint-space Coriolis matrix Cbar (Christoffel symbols)", "31-32",
                     ("q", "qdot"), (Output("Cbar", dyn.Cbar, "row-major"),)),
        FunctionSpec("coriolis_bar_qdot", "Cbar(q, q_dot) q_dot", "31",
                     ("q", "qdot"), (Output("Cbar_qdot", dyn.Cbar_qdot, "Coriolis and centripetal forces"),)),
        FunctionSpec("gravity_bar", "joint-space gravity vector gbar = dU/dq", "25, 33",
                     ("q",), (Output("gbar", dyn.gbar, "gravity forces"),)),
        FunctionSpec("mass_matrix", "reference-velocity inertia M = Gp^-1 (T^T Mbar T + Gd)", "48-50",
                     ("q",), (Output("M", ref.M, "row-major"),)),
        FunctionSpec("coriolis_matrix", "reference-velocity C = Gp^-1 (T^T (Cbar T + Mbar T_dot) + Gb)", "48-50",
                     ("q", "mu"), (Output("C", ref.C, "row-major"),)),
        FunctionSpec("coriolis_mu", "C(q, mu) mu", "49",
                     ("q", "mu"), (Output("C_mu", ref.C_mu, "velocity-dependent terms"),)),
        FunctionSpec("gravity", "reference-velocity gravity g = Gp^-1 T^T gbar", "48-50",
                     ("q",), (Output("g", ref.g, "hover offset"),)),
        FunctionSpec("regressor", "identification regressor Y with mu_ref = Y(q, mu, mu_dot) theta", "49, 51-53",
                     ("q", "mu", "mu_dot"), (Output("Y", model.regressor.Y, "row-major, block-sparse"),)),
        FunctionSpec("base_parameters", "the base parameters theta of the regressor (row i divided by Gp_i)",
                     "51-53", (), (Output("theta", model.regressor.theta, "identifiable combinations"),)),
        FunctionSpec(
            "fused_terms",
            "everything the controllers and the plant need at one state, sharing all subexpressions",
            "4, 5, 49-50, 63, 78",
            ("q", "mu"),
            (Output("xi", model.xi, "task pose"), Output("J", model.J, "Jacobian, row-major"),
             Output("M", ref.M, "row-major"), Output("C_mu", ref.C_mu, "C(q, mu) mu"),
             Output("g", ref.g, "g(q)"), Output("q_dot", T_mu, "T(q) mu"))),
    )
