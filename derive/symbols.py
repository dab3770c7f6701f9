"""SymPy symbols for a robot description: coordinates q, velocities mu and q_dot, parameters."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from amgen.model.description import GAIN_NAMES, RobotDescription, Term


@dataclass(frozen=True)
class ModelSymbols:
    """All symbols of a model, in the fixed order used by every generated backend."""

    q: tuple[sp.Symbol, ...]  # x, y, z, psi, joint angles
    mu: tuple[sp.Symbol, ...]  # v_f, v_l, v_e, omega, joint rates (eq. 5)
    qdot: tuple[sp.Symbol, ...]  # time derivatives of q
    mu_dot: tuple[sp.Symbol, ...]  # time derivatives of mu (the regressor's accelerations)
    scalars: tuple[sp.Symbol, ...]  # scalar parameters, in description order
    gains: dict[str, tuple[sp.Symbol, ...]]  # Gp, Gb, Gd: one symbol per velocity

    @property
    def parameters(self) -> tuple[sp.Symbol, ...]:
        """Every parameter symbol: scalars first, then Gp, Gb, Gd entry by entry."""
        return self.scalars + sum((self.gains[g] for g in GAIN_NAMES), ())

    def parameter(self, name: str) -> sp.Symbol:
        return next(s for s in self.scalars if s.name == name)

    def state(self) -> tuple[sp.Symbol, ...]:
        return self.q + self.mu + self.qdot + self.mu_dot


def model_symbols(desc: RobotDescription) -> ModelSymbols:
    real = dict(real=True)
    q = tuple(sp.Symbol(name, **real) for name in desc.coordinates)
    mu = tuple(sp.Symbol(name, **real) for name in desc.velocities)
    qdot = tuple(
        sp.Symbol(f"{name}'", **real) for name in desc.coordinates
    )  # primes: never a parameter name
    mu_dot = tuple(sp.Symbol(f"{name}'", **real) for name in desc.velocities)
    scalars = tuple(sp.Symbol(p.name, **real) for p in desc.parameters if not p.is_vector)
    gains = {
        g: tuple(
            sp.Symbol(f"{g}_{i}", positive=True) if g == "Gp" else sp.Symbol(f"{g}_{i}", **real)
            for i in range(desc.n)
        )
        for g in GAIN_NAMES
    }
    return ModelSymbols(q, mu, qdot, mu_dot, scalars, gains)


def term_expr(term: Term, syms: ModelSymbols) -> sp.Expr:
    """A description term (number times parameter names, or a multiple of pi) as an expression."""
    value = sp.Rational(term.coefficient.numerator, term.coefficient.denominator)
    for name in term.factors:
        value *= sp.pi if name == "pi" else syms.parameter(name)
    return value


def vector_expr(vector, syms: ModelSymbols) -> sp.Matrix:
    return sp.Matrix([term_expr(t, syms) for t in vector])
