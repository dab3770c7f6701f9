"""Expression printers for the three backends (subclasses of SymPy's code printers).

Shared rules: small integer powers are expanded (``x*x``, never ``pow(x, 2)``), rationals and
floats print as round-trip decimal literals, and symbols print by their name (the IR already
names them ``q[3]``, ``k[5]``, ``t0``).

* C99: functions through the macros ``AM_SIN``, ``AM_COS`` and ``AM_SQRT`` that the generated
  source defines, literals through ``AM_REAL`` (``am_common.h``), so that ``-DAM_USE_FLOAT`` turns
  every call into ``sinf``/``cosf``/``sqrtf`` and every literal into a ``f`` literal.
* C++: templated on ``Scalar``; literals are ``Scalar(0.5)``, functions are found by ADL.
* Python: ``math`` functions on scalars.

:class:`Spellings` prints an expression once for all three backends (the printers differ only in
how they spell literals and functions) and remembers the texts. It writes the text of the nodes
of generated code itself (:class:`_NeutralText`: SymPy's rules, without its printers' dispatch)
and asks SymPy's printers for anything else.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.cxx import CXX11CodePrinter
from sympy.printing.pycode import PythonCodePrinter

from amgen.parallel import forked_map

from .order import ordered_terms, sort_key

# integer powers are printed as products of the base (|n| - 1 multiplications, as the op count
# counts them): the canonical forms keep powers of the cosines of constant angles, up to the
# 6th in hextilt imported without snapping (its angles 3927/2500 for pi/2)
MAX_EXPANDED_POWER = 32


def printed_terms(expr: sp.Add) -> list:
    """The terms of a sum in the order the printers write them: SymPy's (:func:`ordered_terms`),
    but a first term that is a product with a minus swaps with a second that has none
    (``t4*t5 - t1*t2``, not ``-t1*t2 + t4*t5``). The sum is evaluated left to right, and
    ``(-a) + b`` is ``b - a`` to the last bit (one rounding of the same exact value), so the value
    is the same in every backend; the generated Python saves the negation, which C compilers
    fold anyway."""
    terms = ordered_terms(expr)
    if len(terms) > 1 and _minus_product(terms[0]) and not _minus_product(terms[1]):
        if not _negative(terms[1]):  # a negative literal keeps its place
            terms[0], terms[1] = terms[1], terms[0]
    return terms


def _minus_product(term) -> bool:
    return term.is_Mul and _negative(term.args[0])


def _literal(value) -> str:
    text = repr(float(value))
    return text if ("." in text or "e" in text or "inf" in text or "nan" in text) else text + ".0"


class _ExpandedPowers:
    """Mixin: integer powers as repeated products, 1/x for negative powers, literals through
    ``literal`` (a format string such as ``"AM_REAL({})"``)."""

    function_names = {"sin": "sin", "cos": "cos", "sqrt": "sqrt"}
    literal = "{}"

    def _as_ordered_terms(self, expr, order=None):
        return (
            printed_terms(expr)
            if (order or self.order) is None
            else super()._as_ordered_terms(expr, order)
        )

    def _number(self, value) -> str:
        return self.literal.format(_literal(value))

    def _print_Pow(self, expr):
        base, exponent = expr.base, expr.exp
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= MAX_EXPANDED_POWER:
            product = "*".join(
                [self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"] + 1)]
                * abs(int(exponent))
            )
            if int(exponent) < 0:
                one = self._number(1)
                return f"{one}/({product})" if abs(int(exponent)) > 1 else f"{one}/{product}"
            return product if abs(int(exponent)) == 1 else f"({product})"
        if exponent == sp.S.Half:
            return f"{self.function_names['sqrt']}({self._print(base)})"
        if exponent == -sp.S.Half:
            return f"{self._number(1)}/{self.function_names['sqrt']}({self._print(base)})"
        raise ValueError(f"unsupported power in generated code: {expr}")

    def _print(self, expr, **kwargs):
        # SymPy's printers spell many functions themselves (``_print_exp``, ...), bypassing
        # ``_print_Function`` and the C macros: only the functions listed here may be printed.
        if isinstance(expr, sp.Function) and type(expr).__name__ not in self.function_names:
            raise ValueError(f"unsupported function in generated code: {type(expr).__name__}")
        return super()._print(expr, **kwargs)

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name not in self.function_names:
            raise ValueError(f"unsupported function in generated code: {name}")
        return f"{self.function_names[name]}({', '.join(self._print(a) for a in expr.args)})"

    _print_sin = _print_cos = _print_Function

    def _print_Symbol(self, expr):
        return expr.name

    def _print_Integer(self, expr):
        return self._number(expr)

    _print_Rational = _print_Float = _print_Integer

    def _print_Pi(self, expr):
        return self._number(sp.pi)


class CPrinter(_ExpandedPowers, C99CodePrinter):
    function_names = {"sin": "AM_SIN", "cos": "AM_COS", "sqrt": "AM_SQRT"}
    literal = "AM_REAL({})"


class CppPrinter(_ExpandedPowers, CXX11CodePrinter):
    literal = "Scalar({})"


class PyPrinter(_ExpandedPowers, PythonCodePrinter):
    literal = "{}"


PRINTERS = {"c": CPrinter, "cpp": CppPrinter, "python": PyPrinter}


def printer(backend: str):
    return PRINTERS[backend]({"strict": False} if backend != "python" else {})


BACKENDS = tuple(PRINTERS)

# Placeholders of the backend-neutral printing, one character each, and their spellings.
_LITERAL_OPEN, _LITERAL_CLOSE, _SIN, _COS, _SQRT = "\x01", "\x02", "\x03", "\x04", "\x05"
_SPELLING = {
    backend: str.maketrans(
        {
            _LITERAL_OPEN: cls.literal.split("{}")[0],
            _LITERAL_CLOSE: cls.literal.split("{}")[1],
            _SIN: cls.function_names["sin"],
            _COS: cls.function_names["cos"],
            _SQRT: cls.function_names["sqrt"],
        }
    )
    for backend, cls in PRINTERS.items()
}


class _MathMacro(Exception):
    """A product that the C printer spells as a math macro (``M_SQRT1_2``), the others do not."""


class _NeutralPrinter(CPrinter):
    """The C printer with placeholders for literals and functions. The three printers share every
    other rule (SymPy's ``StrPrinter._print_Add`` and ``CodePrinter._print_Mul``, the mixin's
    powers and symbols), except C's math macros, which raise :class:`_MathMacro`."""

    function_names = {"sin": _SIN, "cos": _COS, "sqrt": _SQRT}
    literal = _LITERAL_OPEN + "{}" + _LITERAL_CLOSE

    def _print_Mul(self, expr, **kwargs):
        if expr in self.math_macros:
            raise _MathMacro(expr)
        return super()._print_Mul(expr, **kwargs)

    def _handle_UnevaluatedExpr(self, expr):
        return expr  # SymPy's walks the tree for ``re(x)`` of real x: the IR has none


class _Unprintable(Exception):
    """An expression outside what :class:`_NeutralText` prints: SymPy's printer prints it."""


# precedences of SymPy's ``precedence`` (sympy/printing/precedence.py) for the IR's nodes
_ADD, _MUL, _POW, _FUNC, _ATOM = 40, 50, 60, 70, 1000
_UNARY_MINUS = 0.5 * (_POW + _MUL)  # CodePrinter._print_Mul's level for a lone negated factor
_ONE = _LITERAL_OPEN + _literal(1) + _LITERAL_CLOSE
_FUNCTIONS = {sp.sin: _SIN, sp.cos: _COS}


class _NeutralText:
    """:class:`_NeutralPrinter`'s text, written directly for the nodes of generated code: sums
    (StrPrinter._print_Add), products (CodePrinter._print_Mul), the mixin's powers, literals,
    symbols, sin and cos. The same text in a fraction of the time: SymPy's printers look each
    node's method up along its class's MRO, its precedence likewise, and build the product
    without its sign (``_keep_coeff``) to print it. Anything else raises :class:`_Unprintable`:
    math macros, symbols of other classes, infinities, other functions, non-canonical nesting.
    ``tests/test_printers.py`` compares the two on random trees."""

    def __init__(self, math_macros):
        self._macros = math_macros

    def __call__(self, expr) -> str:
        if not isinstance(expr, sp.Basic):
            raise _Unprintable(expr)
        return self._text(expr)

    def _text(self, e) -> str:
        if e.is_Symbol:
            if type(e) is not sp.Symbol or not e.is_commutative:
                raise _Unprintable(e)
            return e.name
        if e.is_Add:
            return self._sum(e)
        if e.is_Mul:
            return self._product(e)
        if e.is_Pow:
            return self._power(e.base, e.exp)
        if isinstance(e, (sp.Rational, sp.Float)) or e is sp.pi:
            return _LITERAL_OPEN + _literal(e) + _LITERAL_CLOSE
        name = _FUNCTIONS.get(type(e))
        if name is None:
            raise _Unprintable(e)
        return f"{name}({self._text(e.args[0])})"

    def _precedence(self, e) -> float:
        if e.is_Add:
            return _ADD
        if e.is_Mul:
            return _ADD if _negative(e.args[0]) else _MUL
        if e.is_Pow:
            return _POW
        if isinstance(e, sp.Rational) and e.q != 1:
            return _ADD if e.p < 0 else _MUL
        if isinstance(e, (sp.Rational, sp.Float)):
            return _ADD if e < 0 else _ATOM
        return _FUNC if type(e) in _FUNCTIONS else _ATOM

    def _parenthesized(self, e, level: float) -> str:
        text = self._text(e)
        return f"({text})" if self._precedence(e) <= level else text

    def _sum(self, e) -> str:
        parts = []
        for term in printed_terms(e):
            if term.is_Add:
                raise _Unprintable(e)
            text = self._text(term)
            negative = text.startswith("-")
            parts.append(("-", text[1:]) if negative else ("+", text))
        head = ("-" if parts[0][0] == "-" else "") + parts[0][1]
        return head + "".join(f" {sign} {text}" for sign, text in parts[1:])

    def _product(self, e) -> str:
        if e in self._macros:
            raise _Unprintable(e)
        args = e.args
        negative = _negative(args[0])
        if negative:
            coefficient = -args[0]
            factors = list(args[1:]) if coefficient is sp.S.One else [coefficient, *args[1:]]
        else:
            factors = list(args)
        if any(f.is_Pow and f.base.is_Number for f in factors):
            raise _Unprintable(e)  # SymPy's printer multiplies the coefficient back in first
        factors.sort(key=sort_key)
        level = _ADD if negative else _MUL
        numerator, denominator = [], []
        for f in factors:
            if not (f.is_Pow and f.exp.is_Rational and f.exp.is_negative):
                numerator.append(f)
            elif f.exp is sp.S.NegativeOne:
                if f.base.is_Mul:
                    raise _Unprintable(e)  # SymPy brackets these twice
                denominator.append(self._parenthesized(f.base, level))
            else:
                denominator.append(self._power(f.base, -f.exp))
        if len(numerator) == 1 and negative:
            top = [self._parenthesized(numerator[0], _UNARY_MINUS)]
        else:
            top = [self._parenthesized(f, level) for f in numerator] or [_ONE]
        text = ("-" if negative else "") + "*".join(top)
        if len(denominator) > 1:
            return f"{text}/({'*'.join(denominator)})"
        return f"{text}/{denominator[0]}" if denominator else text

    def _power(self, base, exponent) -> str:
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= MAX_EXPANDED_POWER:
            n = int(exponent)
            product = "*".join([self._parenthesized(base, _MUL + 1)] * abs(n))
            if n < 0:
                return f"{_ONE}/({product})" if n < -1 else f"{_ONE}/{product}"
            return product if n == 1 else f"({product})"
        if exponent is sp.S.Half:
            return f"{_SQRT}({self._text(base)})"
        if exponent == -sp.S.Half:
            return f"{_ONE}/{_SQRT}({self._text(base)})"
        raise _Unprintable(exponent)  # SymPy's printer refuses it with its message


def _negative(coefficient) -> bool:
    """Whether a product whose first argument is ``coefficient`` prints with a minus
    (``Mul.could_extract_minus_sign`` for finite coefficients)."""
    return coefficient.is_Number and coefficient.is_extended_negative


class Spellings:
    """The code text of expressions in every backend, each expression printed once (strictly,
    as the Python printer does) and spelled per backend; an expression with a C math macro is
    printed by each backend's printer."""

    def __init__(self):
        self._neutral = _NeutralPrinter({"strict": True})
        self._fast = _NeutralText(self._neutral.math_macros)
        self._texts: dict[sp.Expr, dict[str, str]] = {}

    def text(self, expr: sp.Expr, backend: str) -> str:
        if expr not in self._texts:
            self._texts[expr] = self._print(expr)
        return self._texts[expr][backend]

    def print_ahead(self, exprs, workers: int) -> None:
        """Print ``exprs`` now, shared out between ``workers`` forked processes (in strides, so
        that each gets large and small ones): :meth:`text` then finds them printed. Each text
        depends on its expression only, so the files are the same."""
        todo = [e for e in dict.fromkeys(exprs) if e not in self._texts]
        parts = min(workers, len(todo))
        texts, _ = forked_map(
            lambda i: [self._print(e) for e in todo[i::parts]], range(parts), parts
        )
        for i, part in enumerate(texts):
            self._texts.update(zip(todo[i::parts], part))

    def _print(self, expr: sp.Expr) -> dict[str, str]:
        try:
            neutral = self._fast(expr)
        except _Unprintable:
            try:
                neutral = self._neutral.doprint(expr)
            except _MathMacro:
                return {backend: printer(backend).doprint(expr) for backend in BACKENDS}
        return {backend: _spelled(neutral, backend) for backend in BACKENDS}


def _spelled(neutral: str, backend: str) -> str:
    """A neutral text in a backend's spelling. A bare literal shows its sign where the literal
    has no prefix (Python), and SymPy's sums print a term shown with a sign as ``- term``."""
    if not PRINTERS[backend].literal.startswith("{}"):
        return neutral.translate(_SPELLING[backend])
    unsigned = neutral.replace(f" + {_LITERAL_OPEN}-", f" - {_LITERAL_OPEN}")
    return unsigned.translate(_SPELLING[backend])
