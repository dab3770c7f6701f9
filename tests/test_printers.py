"""The expression printers of the backends (``amgen/codegen/printers.py``), one rule at a time.

Expected texts are written from the printers' documented rules, not copied from their output:
literals are round-trip decimals (C: inside ``AM_REAL``, C++: ``Scalar(...)``), powers up to 4
are repeated products, 1/x and sqrt are spelled out, the functions are the backend's.
"""

import math

import pytest
import sympy as sp
from conftest import expression_trees
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from amgen.codegen.order import ordered_terms
from amgen.codegen.printers import BACKENDS, MAX_EXPANDED_POWER, Spellings, printer

x, y, z = (sp.Symbol(n, real=True) for n in ("x", "y", "z"))
q3 = sp.Symbol("q[3]", real=True)  # the IR names state symbols by their array spelling


def c(e):
    return printer("c").doprint(e)


def cpp(e):
    return printer("cpp").doprint(e)


def py(e):
    return printer("python").doprint(e)


@pytest.mark.parametrize(
    "value, literal",
    [
        (sp.Integer(2), "2.0"),
        (sp.Integer(0), "0.0"),
        (sp.Float(0.5), "0.5"),
        (sp.Rational(1, 4), "0.25"),
        (sp.Rational(1, 3), "0.3333333333333333"),  # the double nearest 1/3, 16 digits round-trip
        (sp.Rational(2, 3), "0.6666666666666666"),
        (sp.Float(1e-5), "1e-05"),
        (sp.Float(9.81), "9.81"),
        (sp.pi, "3.141592653589793"),
    ],
)
def test_literals_are_round_trip_decimals_in_each_backend_spelling(value, literal):
    assert c(value) == f"AM_REAL({literal})"  # AM_REAL(x) is x##f under -DAM_USE_FLOAT
    assert cpp(value) == f"Scalar({literal})"
    assert py(value) == literal
    assert float(literal) == float(value)


def test_float_literals_have_a_decimal_point_so_that_the_f_suffix_is_valid_c():
    for value in (sp.Integer(3), sp.Integer(-7), sp.Integer(10) ** 20):
        text = c(value)[len("AM_REAL(") : -1]
        assert "." in text or "e" in text, text  # "3f" would not be a C literal, "3.0f" is


def test_negative_numbers():
    assert c(sp.Integer(-3)) == "AM_REAL(-3.0)"  # the sign inside the macro: -3.0f in float mode
    assert py(sp.Integer(-3)) == "-3.0"
    assert cpp(sp.Rational(-1, 2)) == "Scalar(-0.5)"
    assert c(-x) == "-x"
    assert c(-2 * x) == "-AM_REAL(2.0)*x"
    assert py(-2 * x) == "-2.0*x"
    assert py(x - y) == "x - y"
    assert py(x - 1) == "x - 1.0"


def test_c_functions_go_through_the_float_switching_macros():
    assert c(sp.sin(x)) == "AM_SIN(x)"  # AM_SIN is sinf under -DAM_USE_FLOAT, else sin
    assert c(sp.cos(q3)) == "AM_COS(q[3])"
    assert c(sp.sqrt(x)) == "AM_SQRT(x)"
    assert "sin(" not in c(sp.sin(x)).replace("AM_SIN(", "")


def test_cpp_and_python_spell_functions_plainly():
    assert cpp(sp.sin(x) * sp.cos(y)) == "sin(x)*cos(y)"  # found by ADL / using std::sin
    assert py(sp.sin(x) * sp.cos(y)) == "sin(x)*cos(y)"  # from math import cos, sin, sqrt
    assert cpp(sp.sqrt(x)) == "sqrt(x)" and py(sp.sqrt(x)) == "sqrt(x)"


@pytest.mark.parametrize("show", [c, cpp, py])
def test_integer_powers_are_products_never_pow(show):
    assert show(x**2) == "(x*x)"
    assert show(x**3) == "(x*x*x)"
    assert show(x**4) == "(x*x*x*x)"
    assert show(q3**2) == "(q[3]*q[3])"
    assert show(y * x**2) == "(x*x)*y"
    for n in range(2, MAX_EXPANDED_POWER + 1):
        text = show(x**n)
        assert "pow" not in text and "**" not in text and text.count("x") == n


def test_reciprocals_and_square_roots():
    assert c(1 / x) == "AM_REAL(1.0)/x"
    assert py(1 / x) == "1.0/x"
    assert py(x**-2) == "1.0/(x*x)"
    assert py(y / x) == "y/x"
    assert py(y / (x * z)) == "y/(x*z)"
    assert py(y / x**2) == "y/(x*x)"
    assert c(1 / sp.sqrt(x)) == "AM_REAL(1.0)/AM_SQRT(x)"
    assert cpp(y / sp.sqrt(x)) == "y/sqrt(x)"


def test_sums_and_products_keep_their_brackets():
    assert py((x + y) * z) == "z*(x + y)"
    assert py(x * (y - z)) == "x*(y - z)"


def test_unsupported_forms_are_refused_not_printed_wrongly():
    with pytest.raises(ValueError):
        c(x ** (MAX_EXPANDED_POWER + 1))  # the IR never produces it, and pow() is not wanted
    with pytest.raises(ValueError):
        py(x ** sp.Rational(1, 3))
    with pytest.raises(ValueError):
        cpp(sp.exp(x))


@pytest.mark.parametrize(
    "expr",
    [
        x - 1,  # a bare negative literal after the first term: "- 1.0" in Python only
        -1 + x * y,
        x * (y - sp.Rational(1, 3)) - sp.Float(2.5) * sp.sin(q3),
        (x + y) ** 2 / sp.sqrt(z) - 1 / (x - 2),
        sp.cos(q3) ** 3 - sp.Integer(-7),
        sp.sqrt(2) / 2 * x,  # C prints M_SQRT1_2 here: printed per backend
        sp.sqrt(2) / 2,
    ],
)
def test_spellings_print_each_backend_as_its_own_printer(expr):
    spellings = Spellings()
    for backend in BACKENDS:
        assert spellings.text(expr, backend) == printer(backend).doprint(expr)


def test_spellings_refuse_what_the_printers_refuse():
    with pytest.raises(ValueError):
        Spellings().text(x ** (MAX_EXPANDED_POWER + 1), "c")


_NAMES = ("t0", "t1", "t10", "t2", "k[3]", "k[12]", "q[1]", "mu[0]", "a", "_x")
_symbols = st.sampled_from([sp.Symbol(n, real=True) for n in _NAMES])
_numbers = st.one_of(
    st.integers(-3, 3).map(sp.Integer),
    st.tuples(st.integers(-5, 5), st.integers(1, 4)).map(lambda p: sp.Rational(*p)),
    st.sampled_from([sp.Float(0.5), sp.Float(-2.25), sp.sqrt(2), sp.pi]),
)
_factors = st.one_of(
    _symbols,
    st.tuples(_symbols, st.integers(-3, 4)).map(lambda p: p[0] ** p[1]),
    st.tuples(_symbols, _symbols).map(lambda p: p[0] + p[1]),  # sums pulled out as factors
    _symbols.map(sp.sin),
    _symbols.map(sp.sqrt),
)
_terms = st.tuples(_numbers, st.lists(_factors, max_size=3)).map(lambda p: sp.Mul(p[0], *p[1]))


@settings(max_examples=300, deadline=None)
@given(st.lists(_terms, min_size=2, max_size=6))
def test_ordered_terms_is_sympys_order_of_a_sum(terms):
    """The printers' fast order of a sum's terms (``ordered_terms``) is SymPy's
    ``as_ordered_terms``, which fixes the text of every generated sum."""
    expr = sp.Add(*terms)
    assume(expr.is_Add)  # the terms may collect into one
    assert ordered_terms(expr) == expr.as_ordered_terms()


_VALUES = st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False)


@settings(max_examples=500, deadline=None)
@given(st.lists(_terms, min_size=2, max_size=6), st.lists(_VALUES, min_size=8, max_size=8))
def test_printed_order_of_a_sum_keeps_its_value_to_the_bit(terms, values):
    """The printers write a sum in SymPy's order but for a leading product with a minus, which
    trades places with a second term without one (``b - a*c`` for ``-a*c + b``). Evaluated by
    Python, the printed sum is the sum of SymPy's order, term after term, to the last bit."""
    from amgen.codegen.printers import printed_terms

    expr = sp.Add(*terms)
    assume(expr.is_Add)
    names = sorted(expr.free_symbols, key=str)
    assume(len(names) <= len(values))
    plain = {n: sp.Symbol(f"v{i}", real=True) for i, n in enumerate(names)}  # valid identifiers
    scope = {"sin": math.sin, "sqrt": math.sqrt, "cos": math.cos}
    scope |= {f"v{i}": abs(v) + 0.5 for i, v in enumerate(values)}  # sqrt of positives only
    try:
        printed = py(expr.xreplace(plain))
        in_order = " + ".join(f"({py(t.xreplace(plain))})" for t in ordered_terms(expr))
    except ValueError:  # a form generated code never has (x**(3/2))
        assume(False)
    try:
        expected = eval(in_order, scope)  # noqa: S307 - the test's own text
    except (ZeroDivisionError, OverflowError):
        assume(False)
    assert eval(printed, scope) == expected or expected != expected  # noqa: S307
    first, second = ordered_terms(expr)[:2]
    if first.is_Mul and first.could_extract_minus_sign() and not second.could_extract_minus_sign():
        assert not printed.startswith("-") and printed_terms(expr)[:2] == [second, first]


# --- the direct neutral text (printers._NeutralText) against SymPy's neutral printer -----------

_IR_SYMBOLS = [sp.Symbol(n, real=True) for n in ("t0", "t1", "t12", "k[3]", "k[12]", "q[1]")]
_IR_NUMBERS = st.one_of(
    st.integers(-3, 3).map(sp.Integer),
    st.tuples(st.integers(-5, 5), st.integers(2, 4)).map(lambda p: sp.Rational(*p)),
    st.sampled_from([sp.Float(0.5), sp.Float(-2.25), sp.Float(1.0), sp.Float(-1.0), sp.pi]),
)


_IR_TREES = expression_trees(
    st.one_of(st.sampled_from(_IR_SYMBOLS), _IR_NUMBERS),
    st.sampled_from([-4, -3, -2, -1, 2, 3, 4]),
    lambda children: st.tuples(children, children).map(lambda p: p[0] / p[1]),
    lambda children: children.map(sp.sqrt),
    lambda children: children.map(lambda e: 1 / sp.sqrt(e)),
    max_leaves=10,
)


def _sympys_neutral_text(expr):
    """SymPy's neutral text, or the exception it raises."""
    from amgen.codegen.printers import _MathMacro, _NeutralPrinter

    try:
        return _NeutralPrinter({"strict": True}).doprint(expr)
    except (_MathMacro, ValueError) as refused:
        return type(refused)


@settings(max_examples=1500, deadline=None)
@given(_IR_TREES)
def test_the_direct_neutral_text_is_sympys(expr):
    """What the direct printer writes is SymPy's text to the character (the generated files
    depend on every bracket and sign); what it does not know, it hands to SymPy."""
    from amgen.codegen.printers import _NeutralPrinter, _NeutralText, _Unprintable

    direct = _NeutralText(_NeutralPrinter().math_macros)
    try:
        text = direct(expr)
    except _Unprintable:
        return
    assert text == _sympys_neutral_text(expr)


@pytest.mark.parametrize(
    "expr",
    [
        x / 2,  # SymPy brackets a positive rational coefficient: (0.5)*x
        sp.Float(0.5) * x,  # but not a float one
        -x / 2,
        -1 / (2 * x),  # a lone bracketed coefficient: -(0.5)/x
        -(x**-2) / 3,
        -x,
        -2 * x * y,
        1 / x,
        -1 / x,
        y / x**2,
        -y / (x * z),
        y / sp.sqrt(x),
        -1 / sp.sqrt(x),
        (x + y) * z,
        -(x + y) * z,
        x * (y - z) / (x + z),
        sp.sin(x) ** 2 * sp.cos(q3),
        sp.Rational(-1, 3) * x / (y * z),
        sp.pi * x,
        x - 1,
        1 - x,
        -1 + x * y,
        (-x) ** 3,
        (x - y) ** 2,
        sp.sqrt(x + y),
        sp.Float(-1.0) * x * y,
    ],
)
def test_the_direct_neutral_text_prints_the_forms_of_generated_code_itself(expr):
    from amgen.codegen.printers import _NeutralPrinter, _NeutralText

    assert _NeutralText(_NeutralPrinter().math_macros)(expr) == _sympys_neutral_text(expr)


@pytest.mark.parametrize(
    "expr",
    [
        sp.sqrt(2) / 2,  # C's M_SQRT1_2
        sp.Dummy("d") * x,  # SymPy prints a Dummy with a leading underscore
        sp.exp(x),
        x ** (MAX_EXPANDED_POWER + 1),
        x ** sp.Rational(1, 3),
        sp.oo * x,
        sp.Symbol("A", commutative=False) * sp.Symbol("B", commutative=False),
    ],
)
def test_the_direct_neutral_text_hands_other_forms_to_sympy(expr):
    from amgen.codegen.printers import _NeutralPrinter, _NeutralText, _Unprintable

    with pytest.raises(_Unprintable):
        _NeutralText(_NeutralPrinter().math_macros)(expr)


@settings(max_examples=1000, deadline=None)
@given(_IR_TREES)
def test_sort_key_is_sympys(expr):
    """``order.sort_key`` (the printers' order of a product's factors) is SymPy's key."""
    from amgen.codegen.order import sort_key

    assert sort_key(expr) == sp.default_sort_key(expr)


@pytest.mark.parametrize(
    "expr",
    [
        sp.Symbol("A", commutative=False) * sp.Symbol("B", commutative=False) * x,
        sp.Dummy("d") ** 2,
        sp.exp(x),  # SymPy keys E**x as exp(x)
        sp.E ** (x + 1),
        3 * (x + y) ** 2,
        sp.sin(x + y) * sp.cos(z),
        sp.Rational(-1, 2) / (x + y),
    ],
)
def test_sort_key_is_sympys_on_other_forms(expr):
    from amgen.codegen.order import sort_key

    assert sort_key(expr) == sp.default_sort_key(expr)


def test_a_robot_turned_by_near_right_angles_is_generated_and_verified(tmp_path):
    """The paper robot with each joint pitched by 1.5708 rad (a URDF's rounded pi/2, kept by
    ``--no-snap``): the canonical forms keep powers of cos(3927/2500) beyond the 4th, which the
    printers refused (a traceback from ``amgen generate``) when they expanded 4 at most. Its
    generated code must pass ``amgen verify`` (C, C++ and Python against SymPy and CasADi)."""
    import subprocess
    import sys

    from amgen.model.description import load_description

    text = load_description("paper").path.read_text(encoding="utf-8")
    for joint in ("q1", "q2", "q3"):
        text = text.replace(f'name = "{joint}"\n', f'name = "{joint}"\nrpy = [1.5708, 0, 0]\n')
    path = tmp_path / "tilted.toml"
    path.write_text(text.replace('name = "paper"', 'name = "tilted"'), encoding="utf-8")
    out = tmp_path / "generated"
    for command in (
        ["generate", "--robot", str(path), "--out", str(out), "--quiet"],
        ["verify", "--robot", str(path), "--states", "5"],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "amgen.cli", *command],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert done.returncode == 0, done.stderr[-2000:]
    code = (out / "c" / "am_tilted.c").read_text(encoding="utf-8")
    assert "AM_COS(AM_REAL(1.5708))" in code  # the angle is there, not snapped
