"""From derived expressions to straight-line code: prepared parameters, CSE, operation counts.

1. Every parameter-only subexpression (``l2*m3``, ``1/Gp_0``, ``g0*(m1 + m2)``) becomes a
   *prepared constant* ``k[i]``, computed once by ``prepare`` when the parameters are set.
2. Each function's outputs go through one common-subexpression elimination pass (SymPy ``cse``),
   which also shares the trigonometric terms; temporaries are ``t0, t1, ...``.
3. Operation counts are taken on that final form (integer powers count as multiplications,
   because the printers expand them).

Symbols are renamed to the spelling of the generated code (``q[3]``, ``k[5]``), so the printers
only deal with arithmetic. Everything is deterministic for a pinned SymPy.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import sympy as sp
from amgen.derive import RobotModel

from .functions import FunctionSpec, function_specs


@dataclass(frozen=True)
class Assignment:
    target: str  # a temporary name, or an output entry such as ("M", 15)
    expr: sp.Expr


@dataclass(frozen=True)
class OutputIR:
    name: str
    rows: int
    cols: int
    entries: tuple[sp.Expr, ...]  # row-major

    @property
    def zero_count(self) -> int:
        return sum(1 for e in self.entries if e == 0)


@dataclass(frozen=True)
class FunctionIR:
    spec: FunctionSpec
    temporaries: tuple[Assignment, ...]
    outputs: tuple[OutputIR, ...]
    ops: Counter

    @property
    def op_total(self) -> int:
        return sum(self.ops.values())


@dataclass(frozen=True)
class PreparedIR:
    """The parameter-only constants: ``k[i] = constants[i]`` after ``temporaries``."""

    parameters: tuple[sp.Symbol, ...]
    temporaries: tuple[Assignment, ...]
    constants: tuple[sp.Expr, ...]
    sources: tuple[sp.Expr, ...]  # what each k[i] stands for, in parameter names (for comments)
    ops: Counter


@dataclass(frozen=True)
class ModelIR:
    model: RobotModel
    prepared: PreparedIR
    functions: tuple[FunctionIR, ...]


class _Lifter:
    """Replaces parameter-only subexpressions by prepared-constant symbols ``k[i]``."""

    def __init__(self, state: frozenset):
        self.state = state
        self.constants: dict[sp.Expr, sp.Symbol] = {}

    def varies(self, e):
        return not e.free_symbols.isdisjoint(self.state)

    def constant(self, e):
        if e.is_Number:
            return e
        if e not in self.constants:
            self.constants[e] = sp.Symbol(f"k[{len(self.constants)}]", real=True)
        return self.constants[e]

    def lift(self, e):
        if not self.varies(e):
            return self.constant(e)
        if e.is_Symbol:
            return e
        if e.is_Add or e.is_Mul:
            fixed = [a for a in e.args if not self.varies(a)]
            varying = [self.lift(a) for a in e.args if self.varies(a)]
            if fixed:
                varying.insert(0, self.constant(e.func(*fixed)))
            return e.func(*varying)
        if e.is_Pow:
            return sp.Pow(self.lift(e.base), e.exp if not self.varies(e.exp) else self.lift(e.exp))
        return e.func(*[self.lift(a) for a in e.args])


def count_ops(assignments) -> Counter:
    """Arithmetic of the final straight-line code: add, mul, div, and each function call."""
    ops: Counter = Counter()
    for a in assignments:
        _count(a.expr, ops)
    return ops


def _count(e, ops: Counter) -> None:
    if e.is_Atom:
        return
    if e.is_Add:
        ops["add"] += len(e.args) - 1
    elif e.is_Mul:
        numbers = [a for a in e.args if a.is_Number]
        factors = len(e.args) - sum(1 for a in numbers if abs(a) == 1)
        ops["mul"] += max(factors - 1, 0)
        ops["mul"] -= sum(1 for a in e.args if a.is_Pow and a.exp.is_Integer and a.exp < 0)
    elif e.is_Pow and e.exp.is_Integer:
        exponent = int(e.exp)
        ops["mul"] += abs(exponent) - 1
        ops["div"] += exponent < 0
    else:
        ops[type(e).__name__.lower()] += 1
    for a in e.args:
        _count(a, ops)


def _code_symbols(model: RobotModel) -> dict:
    """Rename state symbols to their array spelling in the generated code."""
    syms = model.symbols
    rename = {}
    for array, symbols in (("q", syms.q), ("mu", syms.mu), ("qdot", syms.qdot), ("mu_dot", syms.mu_dot)):
        rename.update({s: sp.Symbol(f"{array}[{i}]", real=True) for i, s in enumerate(symbols)})
    return rename


def _cse(exprs, prefix: str):
    temporaries, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix, real=True), order="canonical")
    return tuple(Assignment(str(t), e) for t, e in temporaries), reduced


def _function_ir(spec: FunctionSpec, lifted) -> FunctionIR:
    flat = [e for out in spec.outputs for e in lifted[id(out)]]
    temporaries, reduced = _cse(flat, "t")
    outputs, i = [], 0
    for out in spec.outputs:
        rows, cols = out.shape
        outputs.append(OutputIR(out.name, rows, cols, tuple(reduced[i:i + rows * cols])))
        i += rows * cols
    ops = count_ops(list(temporaries) + [Assignment("", e) for e in reduced])
    return FunctionIR(spec, temporaries, tuple(outputs), ops)


def _prepared_ir(model: RobotModel, lifter: _Lifter) -> PreparedIR:
    params = model.symbols.parameters
    sources = tuple(lifter.constants)
    temporaries, reduced = _cse(list(sources), "c")
    ops = count_ops(list(temporaries) + [Assignment("", e) for e in reduced])
    return PreparedIR(params, temporaries, tuple(reduced), sources, ops)


def model_ir(model: RobotModel) -> ModelIR:
    specs = function_specs(model)
    rename = _code_symbols(model)
    lifter = _Lifter(frozenset(rename.values()))
    lifted = {}
    for spec in specs:
        for out in spec.outputs:
            lifted[id(out)] = [lifter.lift(e.xreplace(rename)) for e in out.matrix]
    functions = tuple(_function_ir(spec, lifted) for spec in specs)
    return ModelIR(model, _prepared_ir(model, lifter), functions)
