"""The IR (``amgen/codegen/ir.py``): parameter lifting, power bases as temporaries, op counts.

Hand-built expressions whose lifted form and operation counts are stated exactly. State symbols
are named like the generated code's (``q[0]``); parameters a, b.
"""

from collections import Counter

import pytest
import sympy as sp
from amgen.derive import derive_model

from amgen.codegen.ir import (
    Assignment,
    _Lifter,
    count_ops,
    factor_sums,
    model_ir,
    name_power_bases,
    reduce_trigonometry,
)

x, y = sp.Symbol("q[0]", real=True), sp.Symbol("q[1]", real=True)
a, b = sp.symbols("a b", real=True)
STATE = frozenset({x, y})


def lifted(expr):
    lifter = _Lifter(STATE)
    result = lifter.lift(expr)
    return result, lifter.constants  # {parameter expression: its k[i] symbol}


def k(i):
    return sp.Symbol(f"k[{i}]", real=True)


def test_parameter_only_expressions_become_one_prepared_constant():
    result, constants = lifted(a * b + sp.sin(a))
    assert result == k(0) and constants == {a * b + sp.sin(a): k(0)}
    result, constants = lifted(sp.Integer(3))
    assert result == 3 and constants == {}  # numbers stay literals


def test_state_dependent_expressions_are_not_lifted():
    result, constants = lifted(x * y + sp.cos(x))
    assert result == x * y + sp.cos(x) and constants == {}


def test_the_parameter_part_of_a_product_and_of_a_sum_is_lifted():
    result, constants = lifted(a * b * x)
    assert constants == {a * b: k(0)} and result == k(0) * x
    result, constants = lifted(x + a + b)
    assert constants == {a + b: k(0)} and result == x + k(0)
    result, constants = lifted(sp.sin(x + a))
    assert constants == {a: k(0)} and result == sp.sin(x + k(0))  # functions only see k


def test_lifting_shares_constants_and_keeps_the_structure():
    expr = a * b * x + a * b * y + sp.sin(a) * sp.cos(x)
    result, constants = lifted(expr)
    assert set(constants) == {a * b, sp.sin(a)}  # a*b once, although it occurs twice
    assert sorted(s.name for s in constants.values()) == ["k[0]", "k[1]"]
    kab, ksin = constants[a * b], constants[sp.sin(a)]
    assert result == kab * x + kab * y + ksin * sp.cos(x)
    assert result.xreplace({kab: a * b, ksin: sp.sin(a)}) == expr


@pytest.mark.parametrize(
    "expr, expected",
    [
        (x + y, {"add": 1}),
        (a * x * y, {"mul": 2}),
        (-x * y, {"mul": 1}),  # -x*y: the negation is free
        (x - y, {"add": 1}),
        (y / x, {"div": 1}),
        (y / (a * x), {"div": 1, "mul": 1}),  # y/(a*x)
        (a * y / x**2, {"mul": 2, "div": 1}),  # a*y/(x*x)
        (-1 / x, {"div": 1}),  # -1.0/x
        (1 / x**2, {"div": 1, "mul": 1}),  # 1.0/(x*x)
        (sp.Rational(2, 3) * x, {"mul": 1}),  # 0.6666666666666666*x
        (x**3, {"mul": 2}),
        ((x + y) ** 2, {"add": 2, "mul": 1}),  # printed as (x + y)*(x + y): the base twice
        (sp.sin(x) ** 2 * a, {"sin": 2, "mul": 2}),
        (sp.sqrt(x + a), {"sqrt": 1, "add": 1}),
        (1 / sp.sqrt(x), {"div": 1, "sqrt": 1}),
    ],
)
def test_count_ops_counts_what_is_printed(expr, expected):
    assert count_ops([Assignment("", expr)]) == Counter(expected)


def test_compound_power_bases_get_a_temporary_each():
    t = [sp.Symbol(f"t{i}", real=True) for i in range(4)]
    temporaries, outputs = name_power_bases((), [(x + y) ** 2 * a], "t")
    assert temporaries == (Assignment("t0", x + y),) and outputs == [a * t[0] ** 2]
    printed = list(temporaries) + [Assignment("", e) for e in outputs]
    assert count_ops(printed) == Counter(add=1, mul=2)

    # nested, innermost first: sin(q0) is a compound base too (a call printed twice otherwise)
    temporaries, outputs = name_power_bases((), [(sp.sin(x) ** 2 + y) ** 2], "t")
    assert temporaries == (Assignment("t0", sp.sin(x)), Assignment("t1", t[0] ** 2 + y))
    assert outputs == [t[1] ** 2]

    # among existing temporaries: inserted before first use, then everything renumbered
    existing = (
        Assignment("t0", x * y),
        Assignment("t1", (t[0] + a) ** 2),
        Assignment("t2", t[1] * x),
    )
    temporaries, outputs = name_power_bases(existing, [t[2], (t[0] + a) ** 3], "t")
    assert temporaries == (
        Assignment("t0", x * y),
        Assignment("t1", t[0] + a),
        Assignment("t2", t[1] ** 2),
        Assignment("t3", t[2] * x),
    )
    assert outputs == [t[3], t[1] ** 3]  # the same base shares the one temporary


def test_symbol_bases_and_single_uses_are_left_alone():
    existing = (Assignment("t0", x**2 + 1 / (x + y)),)
    assert name_power_bases(existing, [y**3 * a], "t") == (existing, [y**3 * a])


@pytest.fixture(scope="module")
def paper_ir():
    return model_ir(derive_model("paper"))


def test_model_functions_use_only_state_prepared_constants_and_temporaries(paper_ir):
    parameters = set(paper_ir.prepared.parameters)
    for fn in paper_ir.functions:
        names = {a.target for a in fn.temporaries}
        exprs = [a.expr for a in fn.temporaries] + [e for o in fn.outputs for e in o.entries]
        for s in set().union(*(e.free_symbols for e in exprs)):
            assert s not in parameters, (fn.spec.name, s)
            arrays = ("q", "mu", "qdot", "mu_dot", "mu_ref", "k")
            assert s.name in names or s.name.split("[")[0] in arrays, s
        outputs = [Assignment("", e) for e in exprs[len(names) :]]
        assert fn.ops == count_ops(list(fn.temporaries) + outputs)
    for source in paper_ir.prepared.sources:
        assert source.free_symbols <= parameters and not source.is_Number, source


def test_no_expanded_power_has_a_compound_base(paper_ir):
    for fn in paper_ir.functions:
        exprs = [a.expr for a in fn.temporaries] + [e for o in fn.outputs for e in o.entries]
        for e in exprs:
            for p in e.atoms(sp.Pow):
                if p.exp.is_Integer and abs(p.exp) >= 2:
                    assert p.base.is_Symbol, (fn.spec.name, p)


# --- trigonometry and shared factors ---------------------------------------------------------

z = sp.Symbol("q[2]", real=True)


def _evaluate(definitions, exprs, values):
    """Numeric values of ``exprs`` after the trigonometric definitions, at ``values``."""
    env = dict(values)
    for symbol, expr in definitions:
        env[symbol] = float(expr.xreplace(env))
    return [float(e.xreplace(env)) for e in exprs]


def test_sums_of_evaluated_angles_come_from_the_addition_identities():
    exprs = [sp.sin(x + y) * a, sp.cos(x + y), sp.sin(x) + sp.cos(y), sp.cos(x) * sp.sin(y)]
    definitions, reduced = reduce_trigonometry(exprs)
    calls = [e for _, e in definitions if isinstance(e, (sp.sin, sp.cos))]
    assert sorted(map(str, calls)) == ["cos(q[0])", "cos(q[1])", "sin(q[0])", "sin(q[1])"]
    assert len(definitions) == 6  # four calls, sin(x + y) and cos(x + y) by the identities
    assert all(not e.atoms(sp.sin, sp.cos) for e in reduced)
    values = {x: 0.3, y: -1.1, a: 2.0}
    expected = [float(e.xreplace(values)) for e in exprs]
    assert _evaluate(definitions, reduced, values) == pytest.approx(expected, abs=1e-15)


def test_an_angle_sum_with_a_part_not_evaluated_is_its_own_angle():
    exprs = [sp.sin(x + y), sp.sin(x)]  # y alone is never needed: sin(x + y) is one call
    definitions, _ = reduce_trigonometry(exprs)
    assert sorted(str(e) for _, e in definitions) == ["sin(q[0] + q[1])", "sin(q[0])"]


def test_multiple_and_negative_angles_and_three_term_sums():
    exprs = [sp.cos(2 * x), sp.sin(x - y), sp.cos(x + y + z), sp.sin(x), sp.cos(y), sp.sin(z)]
    definitions, reduced = reduce_trigonometry(exprs)
    calls = [e for _, e in definitions if isinstance(e, (sp.sin, sp.cos))]
    assert len(calls) == 6  # sin and cos of x, y and z, nothing else
    values = {x: 0.7, y: 0.2, z: -0.4}
    expected = [float(e.xreplace(values)) for e in exprs]
    assert _evaluate(definitions, reduced, values) == pytest.approx(expected, abs=1e-15)


def test_factor_sums_pulls_out_the_most_shared_symbol():
    t1, t2, t3, t4 = sp.symbols("t1 t2 t3 t4", real=True)
    expr = a * t1 * t2 + t1 * t3 + 2 * t1 * t4 + t2 * t3
    factored = factor_sums(expr)
    assert sp.expand(factored - expr) == 0
    assert factored == t1 * (a * t2 + t3 + 2 * t4) + t2 * t3
    assert sum(count_ops([Assignment("", factored)]).values()) < sum(
        count_ops([Assignment("", expr)]).values()
    )
    assert factor_sums(t1 + t2 * t3) == t1 + t2 * t3  # nothing shared: unchanged


def test_fused_functions_call_sin_and_cos_once_per_angle(paper_ir):
    fused = next(f for f in paper_ir.functions if f.spec.name == "fused_terms")
    assert fused.ops["sin"] == fused.ops["cos"] == 4  # psi, q1, q2, q3: nothing else
    assert fused.op_total <= 250
    for fn in paper_ir.functions:
        calls = [a.expr for a in fn.temporaries if isinstance(a.expr, (sp.sin, sp.cos))]
        assert len(calls) == len(set(calls)), fn.spec.name  # each call once
        outputs = [e for o in fn.outputs for e in o.entries]
        assert not any(e.atoms(sp.sin, sp.cos) for e in outputs), fn.spec.name
