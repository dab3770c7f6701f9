"""From derived expressions to straight-line code: prepared parameters, CSE, operation counts.

1. Every parameter-only subexpression (``l2*m3``, ``1/Gp_0``, ``g0*(m1 + m2)``) becomes a
   *prepared constant* ``k[i]``, computed once by ``prepare`` when the parameters are set.
2. Trigonometry is reduced to what the angles require (:func:`reduce_trigonometry`): sin and cos
   are called once per independent angle (a sin/cos pair of the same angle, which compilers
   fuse into one ``sincos``, still counts as two operations), and the sine and cosine of a sum
   of angles whose parts are evaluated anyway come from the angle-addition identities.
3. Each function's outputs go through one common-subexpression elimination pass (SymPy's
   ``cse``, :mod:`amgen.codegen.cse`); temporaries are ``t0, t1, ...``.
4. Integer powers are printed as repeated products (``t3*t3``), so the base of such a power is
   a temporary of its own unless it is a symbol: a compound base is never printed twice.
5. Operation counts are those of the printed code, see :func:`count_ops`.
6. A function whose output solves a linear system (forward dynamics, eq. 49) gets the CSE of the
   system's entries followed by the unrolled sparse LDL^T of :mod:`amgen.codegen.solve`, in
   the same straight-line code (pivots of parameters only are prepared reciprocals).

Symbols are renamed to the spelling of the generated code (``q[3]``, ``k[5]``), so the printers
only deal with arithmetic. Everything is deterministic for a pinned SymPy.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp
from amgen.derive import RobotModel
from amgen.derive.simplify import (
    assembled,
    dependence,
    factored_sum,
    substitute,
    trigonometric_atoms,
)
from sympy.core.mul import _keep_coeff

from amgen.parallel import forked_map

from .cse import cse
from .functions import FunctionSpec, LinearSystem, command_symbols, function_specs
from .solve import ldl_solve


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
    """Replaces parameter-only subexpressions by prepared-constant symbols ``k[i]``.

    Whether a subexpression depends on the state, and its lifted form, are remembered per
    subexpression (the derived trees share many), so each is examined once.
    """

    def __init__(self, state: frozenset):
        self.varies = dependence(state)
        self.constants: dict[sp.Expr, sp.Symbol] = {}
        self._lifted: dict[sp.Expr, sp.Expr] = {}

    def constant(self, e):
        if e.is_Number:
            return e
        symbol = self.constants.get(e)
        if symbol is None:
            symbol = self.constants[e] = sp.Symbol(f"k[{len(self.constants)}]", real=True)
        return symbol

    def fold(self, e):
        """An expression of prepared constants as one prepared constant; others unchanged."""
        if e.is_Atom or not all(s.name.startswith("k[") for s in e.free_symbols):
            return e
        sources = {symbol: source for source, symbol in self.constants.items()}
        return self.constant(e.xreplace(sources))

    def lift(self, e):
        lifted = self._lifted.get(e)
        if lifted is None:
            lifted = self._lifted[e] = self._lift(e)
        return lifted

    def _lift(self, e):
        if not self.varies(e):
            return self.constant(e)
        if e.is_Symbol:
            return e
        if e.is_Add or e.is_Mul:
            varies = [self.varies(a) for a in e.args]
            fixed = [a for a, v in zip(e.args, varies) if not v]
            varying = [self.lift(a) for a, v in zip(e.args, varies) if v]
            if fixed:
                varying.insert(0, self.constant(assembled(e.func, fixed)))
            return assembled(e.func, varying)
        if e.is_Pow:
            return sp.Pow(self.lift(e.base), e.exp if not self.varies(e.exp) else self.lift(e.exp))
        return e.func(*[self.lift(a) for a in e.args])


OP_COUNT_RULE = (
    "operations = the arithmetic of the printed code: each binary +, - (add), * (mul) and / (div), "
    "and each call of sin, cos or sqrt; a negation (unary minus) and a literal cost nothing"
)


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
                denominator.append(
                    sp.Pow(f.base, -f.exp)
                    if f.exp == -1
                    else sp.Pow(f.base, -f.exp, evaluate=False)
                )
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
    for array, symbols in (
        ("q", syms.q),
        ("mu", syms.mu),
        ("qdot", syms.qdot),
        ("mu_dot", syms.mu_dot),
    ):
        rename.update({s: sp.Symbol(f"{array}[{i}]", real=True) for i, s in enumerate(symbols)})
    rename.update({s: s for s in command_symbols(len(syms.q))})  # spelled so already
    return rename


def _symbol_key(symbol: sp.Symbol):
    """``q[10]`` after ``q[9]``: array name, then index."""
    m = re.fullmatch(r"(\w+)\[(\d+)\]", symbol.name)
    return (m.group(1), int(m.group(2))) if m else (symbol.name, -1)


def _linear_angle(arg):
    """An argument ``sum(n_i x_i)`` (integers n_i, symbols x_i) as ``((x_i, n_i), ...)`` ordered
    by symbol, or None for anything else (such an argument is an independent angle)."""
    terms: dict = {}
    for term in sp.Add.make_args(arg):
        coefficient, rest = term.as_coeff_Mul()
        if not (rest.is_Symbol and coefficient.is_Integer):
            return None
        terms[rest] = terms.get(rest, 0) + int(coefficient)
    angle = tuple(sorted(((x, n) for x, n in terms.items() if n), key=lambda t: _symbol_key(t[0])))
    return angle or None


class _Trigonometry:
    """The sines and cosines of one function as temporaries ``_trig<i>``, each computed once:
    a call for an independent angle, the angle-addition identities for a sum of angles."""

    def __init__(self, independent: set):
        self.independent = independent  # angles evaluated by a call (tuples as _linear_angle's)
        self.definitions: list[tuple[sp.Symbol, sp.Expr]] = []
        self.values: dict = {}

    def value(self, angle, kind: str):
        key = (angle, kind)
        if key not in self.values:
            self.values[key] = self._define(angle, kind)
        return self.values[key]

    def _define(self, angle, kind):
        if len(angle) == 1 and angle[0][1] == -1:  # sin(-x) = -sin(x), cos(-x) = cos(x)
            value = self.value(((angle[0][0], 1),), kind)
            return -value if kind == "sin" else value
        if angle in self.independent:
            argument = sp.Add(*[n * x for x, n in angle])
            expr = (sp.sin if kind == "sin" else sp.cos)(argument)
        else:
            if len(angle) > 1:
                u, v = angle[:-1], angle[-1:]
            else:  # n x = (n - 1) x + x
                x, n = angle[0]
                sign = 1 if n > 0 else -1
                u, v = ((x, n - sign),), ((x, sign),)
            su, cu = self.value(u, "sin"), self.value(u, "cos")
            sv, cv = self.value(v, "sin"), self.value(v, "cos")
            expr = su * cv + cu * sv if kind == "sin" else cu * cv - su * sv
        symbol = sp.Symbol(f"_trig{len(self.definitions)}", real=True)
        self.definitions.append((symbol, expr))
        return symbol


def reduce_trigonometry(exprs):
    """Replace every sin and cos in ``exprs`` by a temporary. An angle is *independent* (one call
    of sin and/or cos) unless it is an integer combination of angles that are themselves
    arguments of sin or cos in ``exprs``: then its sine and cosine follow from theirs by the
    angle-addition identities (``sin(a + b) = sin a cos b + cos a sin b``), so no sum of angles
    costs a call when its parts are evaluated anyway. Returns ``(definitions, exprs)``, the
    definitions as ``(symbol, expression)`` in evaluation order."""
    atoms = sorted(trigonometric_atoms(exprs), key=sp.default_sort_key)
    if not atoms:
        return [], list(exprs)
    angles = {a: _linear_angle(a.args[0]) for a in atoms}
    single = {angle[0][0] for angle in angles.values() if angle and len(angle) == 1}
    independent = {
        angle for angle in angles.values() if angle and not all(x in single for x, _ in angle)
    }
    independent |= {((x, 1),) for x in single}
    trig = _Trigonometry(independent)
    replace = {}
    ordered = sorted(atoms, key=lambda a: (len(angles[a] or ()), sp.default_sort_key(a)))
    for atom in ordered:
        kind = "sin" if isinstance(atom, sp.sin) else "cos"
        angle = angles[atom]
        if angle is None:  # not a combination of symbols: its own angle
            angle = ((atom.args[0], 1),)
            trig.independent.add(angle)
        replace[atom] = trig.value(angle, kind)
    return trig.definitions, substitute(exprs, replace)


@dataclass(frozen=True)
class ScForm:
    """A function as the control step and the plant's RK4 evaluate it (``manifest.SC_FORMS``):
    the sines and cosines of the coordinates read from ``sc`` (``sc[i] = sin q_i``,
    ``sc[n + i] = cos q_i``) instead of computed, those of sums of coordinates from them by the
    angle-addition identities.
    """

    function: FunctionIR
    angles: tuple[int, ...]  # the coordinates whose sine and cosine are read from sc


def _coordinate_index(symbol) -> int | None:
    match = re.fullmatch(r"q\[(\d+)\]", symbol.name) if symbol.is_Symbol else None
    return int(match.group(1)) if match else None


def _linear_in_coordinates(e, definitions: dict):
    """``e`` (through the temporaries it names) as ``{coordinate index: integer coefficient}``,
    or None if it is not an integer combination of coordinates."""
    if e.is_Symbol:
        if e in definitions:
            return _linear_in_coordinates(definitions[e], definitions)
        i = _coordinate_index(e)
        return None if i is None else {i: 1}
    if e.is_Add:
        total: Counter = Counter()
        for a in e.args:
            part = _linear_in_coordinates(a, definitions)
            if part is None:
                return None
            total.update(part)
        return {i: c for i, c in total.items() if c}
    coefficient, rest = e.as_coeff_Mul()
    if e.is_Mul and coefficient.is_Integer:
        part = _linear_in_coordinates(rest, definitions)
        return None if part is None else {i: int(coefficient) * c for i, c in part.items()}
    return None


def sc_form(fn: FunctionIR, n: int, only: tuple[str, ...] | None = None) -> ScForm:
    """``fn`` with every sine and cosine of an integer combination of coordinates taken from
    ``sc``: of a coordinate, read once into a temporary (first, as they depend on sc only); of a
    combination, by the angle-addition identities on those (:class:`_Trigonometry`); the
    outputs named in ``only`` (all if None). New temporaries are numbered after the function's;
    temporaries left unused are dropped."""
    definitions = {sp.Symbol(a.target, real=True): a.expr for a in fn.temporaries}
    first = 1 + max((int(a.target[1:]) for a in fn.temporaries), default=-1)
    reads = _ScReads(n, fn.temporaries, first)
    trig, rename, temporaries = _Trigonometry(set()), {}, []
    for a in fn.temporaries:
        if a.target in reads.targets:
            continue
        expr = a.expr.xreplace(rename)
        trigonometric = isinstance(expr, (sp.sin, sp.cos))
        angle = _linear_in_coordinates(expr.args[0], definitions) if trigonometric else None
        if not angle:
            temporaries.append(Assignment(a.target, expr))
            continue
        known = len(trig.definitions)
        key = reads.seed(trig, angle)
        rename[sp.Symbol(a.target, real=True)] = trig.value(key, type(expr).__name__)
        temporaries += [Assignment(str(s), e) for s, e in trig.definitions[known:]]
    first += len(reads.created)
    names = {s: sp.Symbol(f"t{first + i}", real=True) for i, (s, _) in enumerate(trig.definitions)}
    renamed = [(sp.Symbol(t.target, real=True), t.expr.xreplace(names)) for t in temporaries]
    temporaries = reads.assignments + [Assignment(str(names.get(t, t)), e) for t, e in renamed]
    outputs = tuple(
        OutputIR(
            o.name, o.rows, o.cols, tuple(e.xreplace(rename).xreplace(names) for e in o.entries)
        )
        for o in fn.outputs
        if only is None or o.name in only
    )
    temporaries = _live(temporaries, outputs)
    ops = count_ops(temporaries + [Assignment("", e) for o in outputs for e in o.entries])
    return ScForm(FunctionIR(fn.spec, tuple(temporaries), outputs, ops), _sc_angles(temporaries, n))


def _sc_angles(temporaries: list[Assignment], n: int) -> tuple[int, ...]:
    """The coordinates whose sine or cosine ``temporaries`` read from sc."""
    symbols = {s.name for a in temporaries for s in a.expr.free_symbols}
    slots = {int(name[3:-1]) for name in symbols if name.startswith("sc[")}
    return tuple(sorted({slot % n for slot in slots}))


class _ScReads:
    """The temporaries that read ``sc`` in a plant form: a function's own ``t = sin(q[i])`` (and
    cos) become ``t = sc[i]``; a coordinate that only appears in sums gets new ones, numbered from
    ``first``. They seed the identities of :class:`_Trigonometry`."""

    def __init__(self, n: int, temporaries, first: int):
        self.n, self.first = n, first
        self.symbols: dict = {}  # (coordinate index, "sin" | "cos") -> the temporary's symbol
        self.assignments: list[Assignment] = []
        self.created: list[str] = []
        for a in temporaries:
            if isinstance(a.expr, (sp.sin, sp.cos)) and a.expr.args[0].is_Symbol:
                i = _coordinate_index(a.expr.args[0])
                if i is not None:
                    self._add(i, type(a.expr).__name__, a.target)
        self.targets = {a.target for a in self.assignments}

    def _add(self, i: int, kind: str, target: str) -> None:
        self.symbols[i, kind] = sp.Symbol(target, real=True)
        slot = i if kind == "sin" else self.n + i
        self.assignments.append(Assignment(target, sp.Symbol(f"sc[{slot}]", real=True)))

    def seed(self, trig: _Trigonometry, angle: dict) -> tuple:
        """The key of ``angle`` (``{coordinate index: coefficient}``) for ``trig``, each of its
        coordinates' sine and cosine seeded with their reads."""
        for i in angle:
            for kind in ("sin", "cos"):
                if (i, kind) not in self.symbols:
                    self.created.append(f"t{self.first + len(self.created)}")
                    self._add(i, kind, self.created[-1])
                trig.values[((_coordinate(i), 1),), kind] = self.symbols[i, kind]
        return tuple((_coordinate(i), c) for i, c in sorted(angle.items()))


def _coordinate(i: int) -> sp.Symbol:
    return sp.Symbol(f"q[{i}]", real=True)


def _live(temporaries: list[Assignment], outputs) -> list[Assignment]:
    """The temporaries that the outputs need, directly or through other temporaries."""
    needed = {s.name for o in outputs for e in o.entries for s in e.free_symbols}
    kept = []
    for a in reversed(temporaries):
        if a.target in needed:
            kept.append(a)
            needed |= {s.name for s in a.expr.free_symbols}
    return kept[::-1]


def factor_sums(e, memo: dict | None = None):
    """Pull symbols shared by several terms of a sum out of them, greedily (the symbol shared by
    most terms first): ``a*x + a*y + b*z -> a*(x + y) + b*z``, one product saved per term moved
    in but one. Exact; applied after the CSE, where the shared factors are temporaries.
    ``memo`` (subexpression -> its factored form) may be shared between calls: each distinct
    subexpression is then factored once."""
    memo = {} if memo is None else memo
    if e.is_Atom:
        return e
    factored = memo.get(e)
    if factored is None:
        args = tuple([factor_sums(a, memo) for a in e.args])
        f = e.func(*args) if args != e.args else e
        factored = memo[e] = factored_sum(sp.Add.make_args(f), _symbol_or_sum) if f.is_Add else f
    return factored


def _symbol_or_sum(factor) -> bool:
    """What :func:`factor_sums` pulls out: temporaries, inputs and sums (not calls or powers)."""
    return factor.is_Symbol or factor.is_Add


def _recse(assignments, reduced):
    """A second CSE pass over straight-line code: each new temporary goes right before the first
    assignment that needs it (its operands are defined there already)."""
    exprs = [e for _, e in assignments] + list(reduced)
    found, exprs = cse(exprs, sp.numbered_symbols("_re", real=True))
    if not found:
        return assignments, reduced
    count = len(assignments)
    first_use = {}  # a found symbol -> the first expression (an output: count) that uses it
    for i, e in enumerate(exprs):
        for s in e.free_symbols:
            first_use.setdefault(s, min(i, count))
    position = {symbol: first_use.get(symbol, count) for symbol, _ in found}
    for symbol, e in reversed(found):  # a temporary uses earlier ones only: go latest first
        for s in e.free_symbols:
            if s in position:
                position[s] = min(position[s], position[symbol])
    order = sorted(range(len(found)), key=lambda j: (position[found[j][0]], j))
    new = [(found[j][0], found[j][1], position[found[j][0]]) for j in order]
    out, k = [], 0
    for i, (symbol, _) in enumerate(assignments):
        while k < len(new) and new[k][2] <= i:
            out.append(new[k][:2])
            k += 1
        out.append((symbol, exprs[i]))
    out += [x[:2] for x in new[k:]]
    return out, exprs[count:]


def _cse(exprs, prefix: str, trigonometry: bool = False):
    definitions = []
    if trigonometry:
        definitions, exprs = reduce_trigonometry(exprs)
    temporaries, reduced = cse(exprs, sp.numbered_symbols("_cse", real=True))
    assignments = definitions + list(temporaries)
    if trigonometry:
        for _ in range(2):  # factoring exposes new common sums, sharing them new factors
            factored: dict = {}
            assignments = [(s, factor_sums(e, factored)) for s, e in assignments]
            reduced = [factor_sums(e, factored) for e in reduced]
            assignments, reduced = _recse(assignments, reduced)
    rename = {s: sp.Symbol(f"{prefix}{i}", real=True) for i, (s, _) in enumerate(assignments)}
    memo = dict(rename)
    temporaries = tuple(
        Assignment(str(rename[s]), e)
        for (s, _), e in zip(assignments, substitute([e for _, e in assignments], rename, memo))
    )
    return name_power_bases(temporaries, substitute(reduced, rename, memo), prefix)


def _function_ir(spec: FunctionSpec, lifted, lifter: _Lifter) -> FunctionIR:
    flat = [e for out in spec.outputs for e in lifted[id(out)]]
    temporaries, reduced = _cse(flat, "t", trigonometry=True)
    if isinstance(spec.outputs[0].matrix, LinearSystem):
        temporaries, reduced = _solved(spec.outputs[0].matrix, temporaries, reduced, lifter)
    outputs, i = [], 0
    for out in spec.outputs:
        rows, cols = out.shape
        outputs.append(OutputIR(out.name, rows, cols, tuple(reduced[i : i + rows * cols])))
        i += rows * cols
    ops = count_ops(list(temporaries) + [Assignment("", e) for e in reduced])
    return FunctionIR(spec, temporaries, tuple(outputs), ops)


def _lower_nonzeros(system: LinearSystem) -> list[tuple[int, int]]:
    """The structural nonzeros (i, j), i >= j, of a linear system's symmetric matrix."""
    n = system.A.shape[0]
    return [(i, j) for i in range(n) for j in range(i + 1) if system.A[i, j] != 0]


def _system_entries(system: LinearSystem) -> list:
    """A linear system's entries as the IR sees them: A's lower nonzeros, then b."""
    return [system.A[i, j] for i, j in _lower_nonzeros(system)] + list(system.b)


def _solved(system: LinearSystem, temporaries, reduced, lifter: _Lifter):
    """The entries of A and b (after the function's CSE) followed by the unrolled LDL^T solve
    (:func:`amgen.codegen.solve.ldl_solve`), as temporaries ``t<i>`` and the solution x."""
    assert system.A == system.A.T, "the unrolled LDL^T reads the lower triangle only"
    keys = _lower_nonzeros(system)
    A = dict(zip(keys, reduced[: len(keys)]))
    code, x = _recse(*ldl_solve(A, reduced[len(keys) :], lifter.fold))
    offset = len(temporaries)
    rename = {s: sp.Symbol(f"t{offset + i}", real=True) for i, (s, _) in enumerate(code)}
    solve = tuple(Assignment(str(rename[s]), e.xreplace(rename)) for s, e in code)
    return tuple(temporaries) + solve, [v.xreplace(rename) for v in x]


def _prepared_ir(model: RobotModel, lifter: _Lifter) -> PreparedIR:
    params = model.symbols.parameters
    sources = tuple(lifter.constants)
    temporaries, reduced = _cse(list(sources), "c")
    ops = count_ops(list(temporaries) + [Assignment("", e) for e in reduced])
    return PreparedIR(params, temporaries, tuple(reduced), sources, ops)


def model_ir(model: RobotModel, workers: int = 1) -> ModelIR:
    """The IR of every generated function of ``model``; with ``workers`` > 1 the functions'
    CSE runs in that many processes (:func:`_functions_ir`), with the same result."""
    return model_ir_and(model, workers)[0]


def model_ir_and(
    model: RobotModel, workers: int = 1, meanwhile: Callable | None = None
) -> tuple[ModelIR, object]:
    """``(model_ir(model, workers), meanwhile())``: ``meanwhile`` (if given) runs in this
    process while the functions' workers compute, after this process's own functions."""
    specs = function_specs(model)
    rename = _code_symbols(model)
    lifter = _Lifter(frozenset(rename.values()))
    lifted, memo = {}, dict(rename)
    for spec in specs:
        for out in spec.outputs:
            system = isinstance(out.matrix, LinearSystem)
            entries = _system_entries(out.matrix) if system else out.matrix
            lifted[id(out)] = [lifter.lift(e) for e in substitute(entries, rename, memo)]
    functions, alongside = _functions_ir(specs, lifted, lifter, workers, meanwhile)
    return ModelIR(model, _prepared_ir(model, lifter), functions), alongside


def _functions_ir(
    specs, lifted, lifter: _Lifter, workers: int, meanwhile: Callable | None
) -> tuple[tuple[FunctionIR, ...], object]:
    """``(_function_ir of every spec, in order, meanwhile())``. With ``workers`` > 1 the
    functions without a linear system go to forked processes (:func:`amgen.parallel.forked_map`),
    the largest first, while this process does those with one (their solve may add prepared
    constants to ``lifter``, which must stay this process's), then ``meanwhile``. Each
    function's IR depends only on its own expressions, so the result is the serial one."""
    here = [i for i, s in enumerate(specs) if isinstance(s.outputs[0].matrix, LinearSystem)]
    away = sorted(
        (i for i in range(len(specs)) if i not in here),
        key=lambda i: -sum(len(lifted[id(out)]) for out in specs[i].outputs),
    )

    def forked(i):
        fn = _function_ir(specs[i], lifted, lifter)
        return fn.temporaries, fn.outputs, fn.ops

    def here_first():
        done = {i: _function_ir(specs[i], lifted, lifter) for i in here}
        return done, meanwhile() if meanwhile else None

    parts, (done, alongside) = forked_map(forked, away, workers, here_first)
    done |= {i: FunctionIR(specs[i], *part) for i, part in zip(away, parts)}
    return tuple(done[i] for i in range(len(specs))), alongside
