"""The manifest's functions (:mod:`amgen.codegen.manifest`) bound to a robot's derived
expressions: what the IR turns into code."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from amgen.derive import RobotModel

from .manifest import FUNCTIONS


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


def expressions(model: RobotModel) -> dict[str, sp.Matrix]:
    """Every output of the manifest, by name, as a derived matrix (vectors as columns)."""
    dyn, ref = model.dynamics, model.reference
    return {
        "xi": model.xi,
        "J": model.J,
        "T": model.T,
        "T_dot": model.T_dot,
        "q_dot": model.T * sp.Matrix(model.symbols.mu),
        "Mbar": dyn.Mbar,
        "Cbar": dyn.Cbar,
        "Cbar_qdot": dyn.Cbar_qdot,
        "gbar": dyn.gbar,
        "M": ref.M,
        "C": ref.C,
        "C_mu": ref.C_mu,
        "g": ref.g,
        "Y": model.regressor.Y,
        "theta": model.regressor.theta,
    }


def function_specs(model: RobotModel) -> tuple[FunctionSpec, ...]:
    exprs = expressions(model)
    return tuple(
        FunctionSpec(
            f.name,
            f.summary,
            f.equations,
            f.inputs,
            tuple(Output(o.name, exprs[o.name], o.doc) for o in f.outputs),
        )
        for f in FUNCTIONS
    )
