"""The manifest's functions (:mod:`amgen.codegen.manifest`) bound to a robot's derived
expressions: what the IR turns into code."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from amgen.derive import RobotModel

from .manifest import FUNCTIONS


@dataclass(frozen=True)
class LinearSystem:
    """The solution x of ``A x = b``, A symmetric positive definite (given by its derived
    entries, so its structural zeros are known): the IR unrolls the solve
    (:mod:`amgen.codegen.solve`)."""

    A: sp.Matrix
    b: sp.Matrix

    @property
    def shape(self) -> tuple[int, int]:
        return self.b.shape


@dataclass(frozen=True)
class Output:
    name: str  # argument / variable name in the generated code
    matrix: sp.Matrix | LinearSystem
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
    inputs: tuple[str, ...]  # from "q", "mu", "qdot", "mu_dot", "mu_ref" (arrays of the code)
    outputs: tuple[Output, ...]


def command_symbols(n: int) -> tuple[sp.Symbol, ...]:
    """The command mu_ref of eq. 49, spelled as in the generated code (``mu_ref[i]``)."""
    return tuple(sp.Symbol(f"mu_ref[{i}]", real=True) for i in range(n))


def forward_dynamics(model: RobotModel) -> LinearSystem:
    """Eq. 49 solved for mu_dot, as ``(Gp M) mu_dot = Gp (mu_ref - C mu - g)``: ``Gp M = T^T Mbar
    T + Gd`` is symmetric positive definite (Mbar is, Gd >= 0), M itself is not unless Gp is a
    multiple of I. ``Gp_i`` cancels against the ``Gp_i^-1`` of each row (eq. 50)."""
    ref, Gp = model.reference, model.symbols.gains["Gp"]
    n, mu_ref = len(Gp), command_symbols(len(Gp))
    scaled = sp.Matrix(n, n, lambda i, j: Gp[i] * ref.M[i, j])  # row i times Gp_i
    rhs = [Gp[i] * mu_ref[i] - Gp[i] * ref.C_mu[i] - Gp[i] * ref.g[i] for i in range(n)]
    return LinearSystem(scaled, sp.Matrix(rhs))


def expressions(model: RobotModel) -> dict[str, sp.Matrix | LinearSystem]:
    """Every output of the manifest, by name, as a derived matrix (vectors as columns) or, for
    forward dynamics, the linear system it solves."""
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
        "mu_dot": forward_dynamics(model),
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
