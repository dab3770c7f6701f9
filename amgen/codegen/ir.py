"""From derived expressions to straight-line code: prepared parameters, CSE, operation counts.

1. Every parameter-only subexpression (``l2*m3``, ``1/Gp_0``, ``g0*(m1 + m2)``) becomes a
   *prepared constant* ``k[i]``, computed once by ``prepare`` when the parameters are set.
2. Each function's outputs go through one common-subexpression elimination pass (SymPy ``cse``),
   which also shares the trigonometric terms; temporaries are ``t0, t1, ...``.
3. Integer powers are printed as repeated products (``t3*t3``), so the base of such a power is
   a temporary of its own unless it is a symbol: a compound base is never printed twice.
4. Operation counts are those of the printed code, see :func:`count_ops`.

Symbols are renamed to the spelling of the generated code (``q[3]``, ``k[5]``), so the printers
only deal with arithmetic. Everything is deterministic for a pinned SymPy.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import sympy as sp
from sympy.core.mul import _keep_coeff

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


OP_COUNT_RULE = (
    "operations = the arithmetic of the printed code: each binary +, - (add), * (mul) and / (div), "
    "and each call of sin, cos or sqrt; a negation (unary minus) and a literal cost nothing")


def count_ops(assignments) -> Counter:
    """The operations of the printed code of these assignments (:data:`OP_COUNT_RULE`).

    Mirrors the printers (``printers.py``, SymPy's ``CodePrinter._print_Mul`` and
    ``StrPrinter._print_Add``): a sum of n terms prints n - 1 operators; a product prints its
    numerator factors joined by ``*`` and, if it has factors with negative exponents, one ``/``
    and its denominator factors joined by ``*``; a negative coefficient prints as a sign; ``x**n``
    prints ``x`` n times joined by ``*`` (``1/(...)`` for n < 0); ``x**(1/2)`` is ``sqrt(x)``.
    """
    ops: Counter = Counter()
    for a in assignments:
        _count(a.expr, ops)
    return +ops


def _count(e, ops: Counter, times: int = 1) -> None:
    if e.is_Atom:
        return
    if e.is_Add:
        ops["add"] += times * (len(e.args) - 1)
        for a in e.args:
            _count(a, ops, times)
    elif e.is_Mul:
        coefficient, rest = e.as_coeff_Mul()
        if coefficient < 0:
            e = _keep_coeff(-coefficient, rest)
        numerator, denominator = [], []
        for f in sp.Mul.make_args(e):
            if f.is_Pow and f.exp.is_Rational and f.exp.is_negative:
                denominator.append(sp.Pow(f.base, -f.exp) if f.exp == -1 else
                                   sp.Pow(f.base, -f.exp, evaluate=False))
            else:
                numerator.append(f)
        ops["mul"] += times * max(len(numerator) - 1, 0)
        if denominator:
            ops["div"] += times
            ops["mul"] += times * (len(denominator) - 1)
        for f in numerator + denominator:
            _count(f, ops, times)
    elif e.is_Pow and e.exp.is_Integer:
        exponent = int(e.exp)
        ops["mul"] += times * (abs(exponent) - 1)
        ops["div"] += times * (exponent < 0)
        _count(e.base, ops, times * abs(exponent))  # the base is printed |exponent| times
    elif e.is_Pow and abs(e.exp) == sp.S.Half:
        ops["sqrt"] += times
        ops["div"] += times * bool(e.exp.is_negative)
        _count(e.base, ops, times)
    else:
        ops[type(e).__name__.lower()] += times
        for a in e.args:
            _count(a, ops, times)


def _expanded_power_bases(e, found: list) -> None:
    """Collect, innermost first, the non-symbol bases of the powers the printers expand."""
    for a in e.args:
        _expanded_power_bases(a, found)
    if e.is_Pow and e.exp.is_Integer and abs(int(e.exp)) >= 2 and not e.base.is_Atom:
        if e.base not in found:
            found.append(e.base)


def name_power_bases(temporaries, outputs, prefix: str):
    """Give every compound base of an expanded power (``(a + b)**2``) a temporary of its own, so
    that it is computed and printed once (``t = a + b``, ``t*t``). New temporaries go right
    before their first use; then all temporaries are renumbered ``prefix0, prefix1, ...`` in
    order. Returns ``(temporaries, outputs)``."""
    named: dict = {}  # base -> its temporary symbol
    assignments = []  # (symbol, expression) in order

    def hoist(e):
        found: list = []
        _expanded_power_bases(e, found)
        for base in found:
            if base not in named:
                symbol = sp.Dummy(real=True)
                assignments.append((symbol, base.xreplace(named)))
                named[base] = symbol
        return e.xreplace(named)

    for a in temporaries:
        assignments.append((sp.Symbol(a.target, real=True), hoist(a.expr)))
    outputs = [hoist(e) for e in outputs]
    if not named:
        return tuple(temporaries), list(outputs)
    rename = {old: sp.Symbol(f"{prefix}{i}", real=True) for i, (old, _) in enumerate(assignments)}
    temporaries = tuple(Assignment(str(rename[s]), e.xreplace(rename)) for s, e in assignments)
    return temporaries, [e.xreplace(rename) for e in outputs]


def _code_symbols(model: RobotModel) -> dict:
    """Rename state symbols to their array spelling in the generated code."""
    syms = model.symbols
    rename = {}
    for array, symbols in (("q", syms.q), ("mu", syms.mu), ("qdot", syms.qdot), ("mu_dot", syms.mu_dot)):
        rename.update({s: sp.Symbol(f"{array}[{i}]", real=True) for i, s in enumerate(symbols)})
    return rename


def _cse(exprs, prefix: str):
    temporaries, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix, real=True),
                                  order="canonical")
    temporaries = tuple(Assignment(str(t), e) for t, e in temporaries)
    return name_power_bases(temporaries, reduced, prefix)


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
