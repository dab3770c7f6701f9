"""Reference signals for the three motion-control problems of the paper (section 3).

At each control instant t_k = k T0 the simulator asks a reference for the desired end-effector
pose xi_d (4: position and planar orientation) and the desired velocity v_d (4), given t and the
current pose xi (eqs. 1-2):

- position control (3.1): xi_d constant, v_d = 0;
- trajectory tracking (3.2): xi_d(t) and v_d = d xi_d / dt (the analytic derivative);
- path following (3.3, eqs. 75-76): xi_d = [p(s*), xi_od(s*)] with p(s*) the point of the path
  closest to the end-effector, v_d = [v_p, d xi_od/dt] with v_p tangent to the path, |v_p| given.

Expressions come from scenario files and are parsed by :func:`parse_expression`, a whitelist over
Python's ``ast`` that builds SymPy objects itself: nothing in a file is ever evaluated as code.
Derivatives are symbolic (``sympy.diff``) and every function is lambdified once.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Sequence

import numpy as np
import sympy

from amgen.errors import AmgenInputError

KINDS = ("position", "trajectory", "path")
FUNCTIONS = {  # name -> (SymPy function, number of arguments)
    "sin": (sympy.sin, 1),
    "cos": (sympy.cos, 1),
    "tan": (sympy.tan, 1),
    "atan": (sympy.atan, 1),
    "atan2": (sympy.atan2, 2),
    "sqrt": (sympy.sqrt, 1),
    "exp": (sympy.exp, 1),
}
DERIVATIVE_NAMES = (
    "dx",
    "dy",
    "dz",
)  # d p / ds (path) or d xi_d[0:3] / dt (trajectory orientation)
MAX_EXPRESSION_LENGTH = 500
MAX_EXPRESSION_NODES = 200
MAX_EXPRESSION_DEPTH = 32  # nesting of the syntax tree (build() recurses over it)
MAX_STEP_FACTOR = (
    5.0  # default max_step: this many times the s-advance of |v_p| T0 at the path's slowest point
)
MAX_STEP_WINDOW_FRACTION = (
    1 / 20
)  # ... and at most this fraction of the initial scan window (a period)
SCAN_SAMPLES = 2000  # samples of the coarse global scan on the first call
POLISH_STEPS = 3  # final Newton steps on f' = 0 of the closest-point search

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_NODE_NAMES = {
    ast.Attribute: "attribute access",
    ast.Subscript: "a subscript",
    ast.Lambda: "a lambda",
    ast.Compare: "a comparison",
    ast.BoolOp: "a boolean operator",
    ast.IfExp: "a conditional",
    ast.List: "a list",
    ast.Tuple: "a tuple",
    ast.Dict: "a dict",
    ast.Set: "a set",
    ast.ListComp: "a comprehension",
    ast.GeneratorExp: "a comprehension",
    ast.NamedExpr: "an assignment",
    ast.JoinedStr: "an f-string",
    ast.Starred: "a starred argument",
    ast.Slice: "a slice",
    ast.Await: "await",
    ast.Yield: "yield",
}


def symbol(name: str) -> sympy.Symbol:
    """The (real) SymPy symbol that :func:`parse_expression` uses for a variable name."""
    return sympy.Symbol(name, real=True)


# --------------------------------------------------------------------------------------------
# The expression parser


def _tree_depth(tree) -> int:
    """Depth of a syntax tree, iteratively."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((child, d + 1) for child in ast.iter_child_nodes(node))
    return deepest


def parse_expression(text, variables: set[str], where: str) -> sympy.Expr:
    """Parse ``text`` (a string, or a TOML number) into a SymPy expression, safely.

    Allowed: numbers, ``pi``, the names in ``variables``, ``+ - * / **``, unary ``-``/``+``,
    parentheses and calls of ``sin cos tan atan atan2 sqrt exp``. The text goes through
    ``ast.parse`` only; each allowed node is turned into a SymPy object here (never ``eval``,
    ``sympify`` or ``parse_expr``), every other node is an :class:`AmgenInputError` that names
    ``where`` (``"<file>: <key>"``) and the offending piece of text. A power of two numbers is
    computed in floating point so that ``9**9**9`` cannot blow up exact arithmetic.
    """
    allowed = ", ".join(["numbers", "pi", *sorted(variables), "+ - * / **", *FUNCTIONS])

    source = text.strip() if isinstance(text, str) else text

    def fail(problem):
        raise AmgenInputError(f"{where}: {problem} (allowed: {allowed})")

    def fail_in(problem):
        fail(f"{source!r}: {problem}")

    if isinstance(text, bool):
        fail(f"must be an expression or a number, got {text!r}")
    if isinstance(text, (int, float)):
        if not math.isfinite(text):
            fail(f"must be finite, got {text}")
        return sympy.Integer(text) if isinstance(text, int) else sympy.Rational(repr(float(text)))
    if not isinstance(text, str):
        fail(f"must be an expression (a string) or a number, got {_show(text)}")
    if not text.strip():
        fail("empty expression")
    if len(text) > MAX_EXPRESSION_LENGTH:
        fail(f"expression longer than {MAX_EXPRESSION_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        fail_in(f"not a valid expression ({exc.msg}; products need '*', powers '**')")
    except (ValueError, RecursionError, MemoryError):
        fail_in("not a valid expression")
    if sum(1 for _ in ast.walk(tree)) > MAX_EXPRESSION_NODES:
        fail(f"expression with more than {MAX_EXPRESSION_NODES} syntax nodes")
    if _tree_depth(tree) > MAX_EXPRESSION_DEPTH:
        fail(f"expression nested deeper than {MAX_EXPRESSION_DEPTH} levels")

    def piece(node):
        return ast.get_source_segment(source, node) or source

    def build(node):
        if isinstance(node, ast.Constant):
            value = node.value
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                what = "a string" if isinstance(value, (str, bytes)) else f"the constant {value!r}"
                fail_in(f"{what} ({piece(node)}) is not allowed")
            if isinstance(value, int):
                return sympy.Integer(value)
            if not math.isfinite(value):
                fail_in(f"the number {piece(node)} is not finite")
            return sympy.Rational(repr(value))
        if isinstance(node, ast.Name):
            if node.id in variables:
                return symbol(node.id)
            if node.id == "pi":
                return sympy.pi
            if node.id in FUNCTIONS:
                fail_in(f"{node.id!r} is a function: call it, e.g. {node.id}(...)")
            fail_in(f"unknown name {node.id!r}")
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -build(node.operand)
            if isinstance(node.op, ast.UAdd):
                return build(node.operand)
            fail_in(f"the operator in {piece(node)!r} is not allowed")
        if isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                hint = " (use ** for powers)" if isinstance(node.op, ast.BitXor) else ""
                fail_in(f"the operator in {piece(node)!r} is not allowed{hint}")
            left, right = build(node.left), build(node.right)
            if isinstance(node.op, ast.Add):
                return left + right
            if isinstance(node.op, ast.Sub):
                return left - right
            if isinstance(node.op, ast.Mult):
                return left * right
            if isinstance(node.op, ast.Div):
                if right == 0:
                    fail_in(f"division by zero in {piece(node)!r}")
                return left / right
            if left.is_number and right.is_number:  # a number ** a number: in floating point
                try:
                    value = float(left) ** float(right)
                except (OverflowError, ZeroDivisionError, TypeError, ValueError):
                    value = float("nan")
                if isinstance(value, complex) or not math.isfinite(value):
                    fail_in(f"{piece(node)!r} is not a finite real number")
                return sympy.Float(value)
            return left**right
        if isinstance(node, ast.Call):
            name = node.func.id if isinstance(node.func, ast.Name) else None
            if name not in FUNCTIONS:
                fail_in(
                    f"the call {piece(node)!r} is not allowed: only {', '.join(FUNCTIONS)} may "
                    f"be called"
                )
            function, arity = FUNCTIONS[name]
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                fail_in(f"{name} takes plain arguments, no keywords or *args")
            if len(node.args) != arity:
                fail_in(
                    f"{name} takes {arity} argument{'s' if arity > 1 else ''}, got {len(node.args)}"
                )
            return function(*(build(a) for a in node.args))
        what = _NODE_NAMES.get(type(node), f"a {type(node).__name__} node")
        fail_in(f"{what} ({piece(node)}) is not allowed")

    expr = build(tree.body)
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        fail_in("not finite")
    if expr.has(sympy.I):
        fail_in("not real")
    return expr


# --------------------------------------------------------------------------------------------
# References


class Reference:
    """A reference signal: ``at(t, xi) -> (xi_d, v_d)``, both arrays of length 4."""

    kind = ""

    def at(self, t: float, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget any state (a new run starts); stateless references do nothing."""


class PositionReference(Reference):
    """Position control (section 3.1): xi_d constant, v_d = 0."""

    kind = "position"

    def __init__(self, xi_d: Sequence[float]):
        self.xi_d = np.array(xi_d, dtype=float)
        if self.xi_d.shape != (4,) or not np.all(np.isfinite(self.xi_d)):
            raise ValueError(f"xi_d must be 4 finite numbers, got {xi_d!r}")

    def at(self, t, xi):
        return self.xi_d.copy(), np.zeros(4)


class TrajectoryReference(Reference):
    """Trajectory tracking (section 3.2): xi_d(t) and v_d(t) = d xi_d / dt.

    ``xi_d`` holds four expressions in ``t`` (strings for :func:`parse_expression`, numbers or
    SymPy expressions). The orientation ``xi_d[3]`` may also use ``dx, dy, dz``, the time
    derivatives of ``xi_d[0:3]``, so ``"atan2(dy, dx)"`` is the heading of the trajectory. The
    velocity is the analytic derivative (``sympy.diff``); both are lambdified once. The orientation
    is returned as computed (not unwrapped): the controller wraps the orientation error.
    """

    kind = "trajectory"

    def __init__(self, xi_d: Sequence, where: str = "reference.xi_d"):
        if len(xi_d) != 4:
            raise AmgenInputError(
                f"{where}: must be a list of 4 expressions in t, got {_show(xi_d)}"
            )
        self.where = where
        t = symbol("t")
        position = [_expression(e, {"t"}, f"{where}[{i}]") for i, e in enumerate(xi_d[:3])]
        derivatives = [sympy.diff(e, t) for e in position]
        orientation = _expression(xi_d[3], {"t", *DERIVATIVE_NAMES}, f"{where}[3]")
        orientation = orientation.subs(dict(zip(map(symbol, DERIVATIVE_NAMES), derivatives)))
        self.expressions = (*position, orientation)
        self.velocities = (*derivatives, sympy.diff(orientation, t))
        self._f = sympy.lambdify(t, [*self.expressions, *self.velocities], modules="math")
        self.at(0.0, np.zeros(4))  # a trajectory that cannot be evaluated at t = 0 fails now

    def at(self, t, xi):
        values = _evaluate(self._f, float(t), self.where, "t")
        return values[:4], values[4:]


class PathReference(Reference):
    """Path following (section 3.3, eqs. 75-76) on a path p(s) with a desired speed |v_p|.

    Closest point. The reference keeps the path parameter s as its state. On the first call
    (and after :meth:`reset`) a coarse global scan of ``scan = (s_lo, s_hi)`` finds the closest
    sample: by default one period of p starting at ``s0`` (SymPy's ``periodicity``); a non-periodic
    path needs an explicit ``scan``. Among (nearly) equidistant samples the one nearest to ``s0``
    wins; the sample is then refined locally. On every later call the search is LOCAL: it
    minimises f(s) = |p(s) - x|^2 over [s_prev - max_step, s_prev + max_step] by projected Newton
    (f' = 2 (p - x).p', f'' = 2 (|p'|^2 + (p - x).p''), clamped to the interval, backtracking
    when f does not decrease, a move to the downhill end of the interval where f'' <= 0). If the
    result is not a (KKT) minimiser on the interval, a bracket search (samples, then golden
    section) is the fallback. Where f is flat (x at a centre of curvature) s stays. So s moves by
    at most ``max_step`` per call and never jumps to another branch where the path crosses
    itself: the reference keeps following the branch the end-effector was on.

    ``max_step`` defaults to ``MAX_STEP_FACTOR * speed * T0 / min |p'(s)|`` over the scan window
    (the s-advance of the desired speed at the slowest point of the path, times 5, so that the
    end-effector may run ahead of |v_p|), capped at 1/20 of the window.

    Output: xi_d = [p(s*), xi_od(s*)], v_d = [v_p, xi_od_dot] with
    v_p = |v_p| (cos a cos b, sin a cos b, sin b) (eq. 75), a = atan2(dy/ds, dx/ds),
    b = atan2(dz/ds, |(dx/ds, dy/ds)|) (eq. 76, atan2: the direction of increasing s), and
    xi_od_dot = (d xi_od / ds) s_dot with s_dot = |v_p| / |p'(s*)| (0 where p' = 0, a cusp, where
    the direction falls back to atan2(0, 0) = 0). The orientation expression may use ``dx, dy,
    dz`` (the components of dp/ds). All derivatives are symbolic, lambdified once.
    """

    kind = "path"

    def __init__(
        self,
        p: Sequence,
        orientation,
        speed: float,
        s0: float = 0.0,
        max_step: float | None = None,
        scan: tuple[float, float] | None = None,
        where: str = "reference",
        T0: float = 0.1,
    ):
        self.where = where
        if len(p) != 3:
            raise AmgenInputError(
                f"{where}.p: must be a list of 3 expressions in s, got {_show(p)}"
            )
        s = symbol("s")
        self.p = tuple(_expression(e, {"s"}, f"{where}.p[{i}]") for i, e in enumerate(p))
        dp = [sympy.diff(e, s) for e in self.p]
        ddp = [sympy.diff(e, s) for e in dp]
        if all(d == 0 for d in dp):
            raise AmgenInputError(f"{where}.p: the path does not depend on s")
        xi_od = _expression(orientation, {"s", *DERIVATIVE_NAMES}, f"{where}.orientation")
        self.orientation = xi_od.subs(dict(zip(map(symbol, DERIVATIVE_NAMES), dp)))
        self.speed, self.s0 = float(speed), float(s0)
        self._geometry = sympy.lambdify(s, [*self.p, *dp, *ddp], modules="math")
        self._orient = sympy.lambdify(
            s, [self.orientation, sympy.diff(self.orientation, s)], modules="math"
        )
        if scan is None:
            period = _period(self.p, s)
            if period is None:
                raise AmgenInputError(
                    f"{where}.scan: the path is not periodic in s, so give the window "
                    "scan = [s_min, s_max] searched for the closest point on the first call"
                )
            scan = (self.s0, self.s0 + period)
        self.scan = (float(scan[0]), float(scan[1]))
        samples = [(float(si), self._values(si)) for si in np.linspace(*self.scan, SCAN_SAMPLES)]
        self._grid = [(si, v[0:3]) for si, v in samples]
        if max_step is None:
            slowest = min(float(np.linalg.norm(v[3:6])) for _, v in samples)
            window = self.scan[1] - self.scan[0]
            max_step = window * MAX_STEP_WINDOW_FRACTION
            if slowest > 0:
                max_step = min(max_step, MAX_STEP_FACTOR * self.speed * T0 / slowest)
        self.max_step = float(max_step)
        _evaluate(
            self._orient, self.s0, f"{where}.orientation", "s"
        )  # fails now, not in the first step
        self._s = None

    # -- state --------------------------------------------------------------------------------

    @property
    def s(self) -> float | None:
        """The path parameter of the last closest point (None before the first call)."""
        return self._s

    def reset(self, s: float | None = None) -> None:
        """Start again: the next call scans globally (``s=None``) or searches locally around
        ``s``."""
        self._s = None if s is None else float(s)

    # -- evaluation ---------------------------------------------------------------------------

    def _values(self, s):
        return _evaluate(self._geometry, float(s), self.where, "s")

    def _tangent(self, s):
        return self._values(s)[3:6]

    def _fgh(self, s, x):
        v = self._values(s)
        r = v[0:3] - x
        return float(r @ r), float(2 * r @ v[3:6]), float(2 * (v[3:6] @ v[3:6] + r @ v[6:9]))

    def at(self, t, xi):
        x = np.asarray(xi, dtype=float)[:3]
        if self._s is None:
            self._s = self._initial(x)
        else:
            self._s = self._local(x, self._s, self._s - self.max_step, self._s + self.max_step)
        s = self._s
        v = self._values(s)
        dp = v[3:6]
        a = math.atan2(dp[1], dp[0])  # eq. 76
        b = math.atan2(dp[2], math.hypot(dp[0], dp[1]))
        v_p = self.speed * np.array(
            [math.cos(a) * math.cos(b), math.sin(a) * math.cos(b), math.sin(b)]
        )  # eq. 75
        norm = float(np.linalg.norm(dp))
        s_dot = self.speed / norm if norm > 0 else 0.0
        xi_od, dxi_od_ds = _evaluate(self._orient, s, self.where, "s")
        return np.array([*v[0:3], xi_od]), np.array([*v_p, dxi_od_ds * s_dot])

    # -- closest point ------------------------------------------------------------------------

    def _initial(self, x):
        """Coarse global scan of the window; the first near-minimal sample, refined locally."""
        distances = np.array([float((point - x) @ (point - x)) for _, point in self._grid])
        best = float(distances.min())
        i = int(np.argmax(distances <= best * (1 + 1e-9) + 1e-18))
        lo = self._grid[max(i - 1, 0)][0]
        hi = self._grid[min(i + 1, len(self._grid) - 1)][0]
        return self._local(x, self._grid[i][0], lo, hi)

    def _local(self, x, s_start, lo, hi):
        """A minimiser of |p(s) - x|^2 on [lo, hi] near s_start: projected Newton, bracket
        fallback."""
        tol = 1e-13 * (1 + abs(s_start)) + 1e-15 * (hi - lo)
        s = min(max(s_start, lo), hi)
        f, g, h = self._fgh(s, x)
        for _ in range(50):
            speed2 = float(self._tangent(s) @ self._tangent(s))
            if h > 1e-9 * speed2:
                target = s - g / h
            elif abs(g) > 1e-12 * (1 + math.sqrt(f)) * (1 + math.sqrt(speed2)):
                target = lo if g > 0 else hi  # concave here: go downhill to the end of the interval
            else:
                break  # flat (x at a centre of curvature): stay
            s_new = min(max(target, lo), hi)
            f_new, g_new, h_new = self._fgh(s_new, x)
            while f_new > f and abs(s_new - s) > tol:  # backtrack
                s_new = s + 0.5 * (s_new - s)
                f_new, g_new, h_new = self._fgh(s_new, x)
            if f_new > f:
                break
            step = abs(s_new - s)
            s, f, g, h = s_new, f_new, g_new, h_new
            if step <= tol:
                break
        speed2 = float(self._tangent(s) @ self._tangent(s))
        for _ in range(POLISH_STEPS):  # Newton on f' = 0 without the f test: f is flat to rounding
            if not h > 1e-9 * speed2:  # near the minimum, f' is not (s to ~1e-16 instead of ~1e-10)
                break
            s_new = min(max(s - g / h, lo), hi)
            f_new, g_new, h_new = self._fgh(s_new, x)
            if not abs(g_new) < abs(g):
                break
            s, f, g, h = s_new, f_new, g_new, h_new
            speed2 = float(self._tangent(s) @ self._tangent(s))
        scale = 1e-7 * (1 + math.sqrt(f)) * (1 + math.sqrt(speed2))
        interior = lo < s < hi and abs(g) <= scale and h >= -1e-9 * speed2
        if interior or (s <= lo and g >= -scale) or (s >= hi and g <= scale):
            return s
        return self._bracket(x, s_start, lo, hi)

    def _bracket(self, x, s_start, lo, hi, samples=33):
        """Fallback: the best of ``samples`` points (ties: nearest s_start), then golden section."""
        grid = np.linspace(lo, hi, samples)
        f = np.array([self._fgh(si, x)[0] for si in grid])
        candidates = np.flatnonzero(f <= f.min() * (1 + 1e-12) + 1e-24)
        i = int(candidates[np.argmin(np.abs(grid[candidates] - s_start))])
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, samples - 1)]
        ratio = (math.sqrt(5) - 1) / 2
        c, d = b - ratio * (b - a), a + ratio * (b - a)
        fc, fd = self._fgh(c, x)[0], self._fgh(d, x)[0]
        while b - a > 1e-12 * (1 + abs(a)):
            if fc <= fd:
                b, d, fd = d, c, fc
                c = b - ratio * (b - a)
                fc = self._fgh(c, x)[0]
            else:
                a, c, fc = c, d, fd
                d = a + ratio * (b - a)
                fd = self._fgh(d, x)[0]
        s = 0.5 * (a + b)
        return s if self._fgh(s, x)[0] <= f[i] else float(grid[i])


# --------------------------------------------------------------------------------------------
# From a [reference] table


def make_reference(spec: dict, where: str, *, T0: float = 0.1) -> Reference:
    """A reference from a validated-or-not ``[reference]`` table of a scenario file.

    ``where`` names the table (``"scenarios/x.toml: reference"``); errors name the key under it.
    ``T0`` (the control period) only sets the default ``max_step`` of a path.

    - ``kind = "position"``: ``xi_d = [x, y, z, xi_o]`` (numbers or constant expressions, "pi/4");
    - ``kind = "trajectory"``: ``xi_d = [4 expressions in t]``; xi_d[3] may use dx, dy, dz (d/dt);
    - ``kind = "path"``: ``p = [3 expressions in s]``, ``orientation`` (in s, dx, dy, dz = dp/ds),
      ``speed`` (> 0, m/s), optional ``s0`` (default 0), ``max_step`` (> 0), ``scan = [lo, hi]``.
    """

    def fail(key, problem):
        raise AmgenInputError(f"{where}.{key}: {problem}")

    if not isinstance(spec, dict):
        raise AmgenInputError(f"{where}: must be a table, got {_show(spec)}")
    if "kind" not in spec:
        fail("kind", f"missing required key ({', '.join(KINDS)})")
    kind = spec["kind"]
    if kind not in KINDS:
        fail("kind", f"unknown kind {kind!r} (allowed: {', '.join(KINDS)})")
    required, optional = {
        "position": (("xi_d",), ()),
        "trajectory": (("xi_d",), ()),
        "path": (("p", "orientation", "speed"), ("s0", "max_step", "scan")),
    }[kind]
    allowed = {"kind", *required, *optional}
    for key in spec:
        if key not in allowed:
            fail(key, f"unknown key for kind = {kind!r} (allowed: {', '.join(sorted(allowed))})")
    for key in required:
        if key not in spec:
            fail(key, f"missing required key for kind = {kind!r}")

    def entries(key, count):
        value = spec[key]
        if not isinstance(value, (list, tuple)) or len(value) != count:
            fail(key, f"must be a list of {count} entries, got {_show(value)}")
        return list(value)

    def number(key, positive=False):
        value = spec[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(key, f"must be a number, got {_show(value)}")
        if not math.isfinite(value):
            fail(key, f"must be finite, got {value}")
        if positive and value <= 0:
            fail(key, f"must be > 0, got {value}")
        return float(value)

    if kind == "position":
        xi_d = [
            float(parse_expression(e, set(), f"{where}.xi_d[{i}]"))
            for i, e in enumerate(entries("xi_d", 4))
        ]
        return PositionReference(xi_d)
    if kind == "trajectory":
        return TrajectoryReference(entries("xi_d", 4), where=f"{where}.xi_d")
    p = entries("p", 3)
    speed = number("speed", positive=True)
    s0 = number("s0") if "s0" in spec else 0.0
    max_step = number("max_step", positive=True) if "max_step" in spec else None
    scan = None
    if "scan" in spec:
        scan = entries("scan", 2)
        for i, v in enumerate(scan):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                fail(f"scan[{i}]", f"must be a finite number, got {_show(v)}")
        if not scan[0] < scan[1]:
            fail("scan", f"must be [s_min, s_max] with s_min < s_max, got {scan}")
    return PathReference(
        p, spec["orientation"], speed, s0=s0, max_step=max_step, scan=scan, where=where, T0=T0
    )


# --------------------------------------------------------------------------------------------
# Helpers


def _expression(value, variables, where):
    return value if isinstance(value, sympy.Basic) else parse_expression(value, variables, where)


def _evaluate(function, value, where, name):
    try:
        result = np.array(function(value), dtype=float)
    except (ValueError, OverflowError, ZeroDivisionError, TypeError) as exc:
        raise AmgenInputError(f"{where}: cannot be evaluated at {name} = {value}: {exc}") from None
    if not np.all(np.isfinite(result)):
        raise AmgenInputError(f"{where}: is not finite at {name} = {value}")
    return result


def _period(expressions, s):
    """The common period of the non-constant expressions in s, or None if there is none."""
    from sympy.calculus.util import lcim, periodicity

    periods = []
    for e in expressions:
        if not e.has(s):
            continue
        try:
            period = periodicity(e, s)
        except (
            Exception
        ):  # periodicity may give up (NotImplementedError, ...): treat as not periodic
            return None
        if period is None or period == 0:
            return None
        periods.append(sympy.nsimplify(period) if period.is_Float else period)
    try:
        common = periods[0] if len(periods) == 1 else lcim(periods)
    except Exception:
        return None
    if common is None or not common.is_number or not common.is_positive:
        return None
    return float(common)


def _show(value) -> str:
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."
