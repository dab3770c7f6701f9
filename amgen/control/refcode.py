"""Code generation for a scenario: its reference and the closed-loop control step, in C and Python.

From a validated scenario (:mod:`amgen.scenario`) and the reference it builds
(:mod:`amgen.references`), :func:`scenario_files` renders, through the same IR conventions (one
SymPy ``cse`` pass per function, ``order="canonical"``) and the same printers as the robot's
model:

* ``c/am_<sid>_reference.{h,c}`` and ``python/am_<sid>_reference.py``: the reference of
  section 3 - a constant pose (3.1), ``xi_d(t)`` with its analytic ``v_d(t)`` (3.2), or path
  following (3.3, eqs. 75-76: ``p(s)``, its tangent and second derivative, the orientation and
  its s-derivative as straight-line code, then the closest-point search of
  :class:`amgen.references.PathReference` with fixed bounds on every loop, listed in
  :data:`PATH_BOUNDS`, so that the time of a step is bounded);
* ``c/am_<sid>_loop.{h,c}``: the control step (reference -> kinematic controller eqs. 63/90 ->
  dynamic compensation eq. 78 -> saturation) with its state in a caller-owned struct, and the
  whole closed loop with the plant (eq. 49) for ``amgen simulate --backend c``.

``<sid>`` is the scenario name with ``-`` as ``_``. The Python reference repeats the C arithmetic
operation for operation (scalar ``math``, same order), so both backends round identically.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from amgen.codegen.printers import CPrinter, PyPrinter
from amgen.control.references import PathReference, PositionReference, TrajectoryReference, symbol
from amgen.control.scenario import Scenario, scenario_id

# Fixed bounds of the closest-point search (path following); the Python reference has the same
# loops unbounded or with these bounds (references.py: 50 Newton steps, 2000 scan samples).
PATH_BOUNDS = {
    "scan_samples": 2000,  # first call only: coarse global scan of the window
    "newton": 50,  # projected Newton iterations per call
    "polish": 3,  # final Newton steps on f' = 0 (f is flat to rounding near the minimum)
    "backtrack": 60,  # halvings of one Newton step (0.5^60 ~ 1e-18 of max_step)
    "bracket_samples": 33,  # fallback: samples of the local interval ...
    "golden": 80,  # ... then golden-section iterations (0.618^80 ~ 2e-17)
}


class _RefC(CPrinter):
    function_names = {
        "sin": "AM_SIN",
        "cos": "AM_COS",
        "sqrt": "AM_SQRT",
        "tan": "AM_TAN",
        "atan": "AM_ATAN",
        "atan2": "AM_ATAN2",
        "exp": "AM_EXP",
    }
    pow_name = "AM_POW"


class _RefPy(PyPrinter):
    function_names = {
        "sin": "sin",
        "cos": "cos",
        "sqrt": "sqrt",
        "tan": "tan",
        "atan": "atan",
        "atan2": "atan2",
        "exp": "exp",
    }
    pow_name = "pow"


def _general_pow(self, expr):
    try:
        return super(type(self), self)._print_Pow(expr)
    except ValueError:
        return f"{self.pow_name}({self._print(expr.base)}, {self._print(expr.exp)})"


for _cls in (_RefC, _RefPy):
    _cls._print_Pow = _general_pow
    _cls._print_tan = _cls._print_atan = _cls._print_atan2 = _cls._print_exp = _cls._print_Function


def _printer(backend: str):
    return _RefC({"strict": False}) if backend == "c" else _RefPy()


def _function(name: str, variable: str, outputs: list[sp.Expr], backend: str, summary: str) -> dict:
    """One straight-line function of a scalar variable: CSE temporaries r0.., outputs out[i]."""
    var = symbol(variable)
    exprs = [sp.sympify(e).xreplace({var: sp.Symbol(variable, real=True)}) for e in outputs]
    temporaries, reduced = sp.cse(
        exprs, symbols=sp.numbered_symbols("r", real=True), order="canonical"
    )
    from amgen.codegen.ir import Assignment, count_ops  # the model's operation counts

    pr = _printer(backend)
    ops = count_ops(
        [Assignment(str(t), e) for t, e in temporaries] + [Assignment("", e) for e in reduced]
    )
    return dict(
        name=name,
        variable=variable,
        summary=summary,
        size=len(outputs),
        temporaries=[(str(t), pr.doprint(e)) for t, e in temporaries],
        outputs=[pr.doprint(e) for e in reduced],
        ops=sum(ops.values()),
    )


def _literal(value: float, backend: str) -> str:
    text = repr(float(value))
    text = text if ("." in text or "e" in text) else text + ".0"
    return f"AM_REAL({text})" if backend == "c" else text


def _hex(value: float, single: bool) -> str:
    """An exact C99 hexadecimal literal of ``value`` (rounded to float first when ``single``)."""
    if single:
        return float(np.float32(value)).hex() + "f"
    return float(value).hex()


def _config_values(scenario: Scenario) -> list[tuple[str, list[float] | float]]:
    s = scenario
    return [
        ("Gamma", list(s.Gamma)),
        ("sigma", list(s.sigma)),
        ("K2", list(s.K2)),
        ("q_d", list(s.q_d)),
        ("damping", s.damping),
        ("Omega", list(s.Omega)),
        ("sigma_mu", list(s.sigma_mu)),
        ("T0", s.T0),
        ("lower", list(s.lower)),
        ("upper", list(s.upper)),
    ]


def reference_context(scenario: Scenario, backend: str) -> dict:
    """The template context of the scenario's reference for one backend ("c" or "python")."""
    ref = scenario.make_reference()
    context = dict(kind=ref.kind, bounds=PATH_BOUNDS)
    lit = lambda v: _literal(v, backend)  # noqa: E731
    if isinstance(ref, PositionReference):
        context["xi_d"] = [lit(v) for v in ref.xi_d]
        context["ops"] = 0
    elif isinstance(ref, TrajectoryReference):
        fn = _function(
            "trajectory",
            "t",
            [*ref.expressions, *ref.velocities],
            backend,
            "xi_d(t) (out[0..3]) and v_d(t) = d xi_d / dt (out[4..7]), eqs. 1-2",
        )
        context.update(
            trajectory=fn,
            ops=fn["ops"],
            expressions=[str(e) for e in ref.expressions],
            velocities=[str(e) for e in ref.velocities],
        )
    elif isinstance(ref, PathReference):
        s = symbol("s")
        dp = [sp.diff(e, s) for e in ref.p]
        ddp = [sp.diff(e, s) for e in dp]
        geometry = _function(
            "geometry",
            "s",
            [*ref.p, *dp, *ddp],
            backend,
            "p(s) (out[0..2]), dp/ds (out[3..5]), d2p/ds2 (out[6..8])",
        )
        orientation = _function(
            "orientation",
            "s",
            [ref.orientation, sp.diff(ref.orientation, s)],
            backend,
            "xi_od(s) (out[0]) and d xi_od / ds (out[1])",
        )
        context.update(
            geometry=geometry,
            orientation=orientation,
            ops=geometry["ops"] + orientation["ops"],
            p=[str(e) for e in ref.p],
            orientation_text=str(ref.orientation),
            speed=lit(ref.speed),
            max_step=lit(ref.max_step),
            scan_lo=lit(ref.scan[0]),
            scan_hi=lit(ref.scan[1]),
            speed_value=ref.speed,
            max_step_value=ref.max_step,
            scan_values=ref.scan,
        )
    context["lit"] = lit
    return context


def scenario_context(scenario: Scenario, desc, backend: str) -> dict:
    sid = scenario_id(scenario)
    config = [
        dict(
            name=name,
            numbers=value if isinstance(value, list) else [value],
            is_vector=isinstance(value, list),
            double=[_hex(v, False) for v in (value if isinstance(value, list) else [value])],
            single=[_hex(v, True) for v in (value if isinstance(value, list) else [value])],
        )
        for name, value in _config_values(scenario)
    ]
    source = scenario.path.name if scenario.path.parent.name == "scenarios" else scenario.path.name
    return dict(
        sid=sid,
        prefix=f"am_{sid}",
        PREFIX=f"AM_{sid.upper()}",
        robot=desc.name,
        rp=f"am_{desc.name}",
        RP=f"AM_{desc.name.upper()}",
        n=desc.n,
        scenario=scenario.name,
        summary=scenario.summary,
        source=source,
        config=config,
        current_error=int(scenario.current_error),
        substeps=scenario.substeps,
        reference=reference_context(scenario, backend),
    )


SCENARIO_FILES = (
    ("c/reference.h.j2", "c", "c/am_{sid}_reference.h"),
    ("c/reference.c.j2", "c", "c/am_{sid}_reference.c"),
    ("c/loop.h.j2", "c", "c/am_{sid}_loop.h"),
    ("c/loop.c.j2", "c", "c/am_{sid}_loop.c"),
    ("python/reference.py.j2", "python", "python/am_{sid}_reference.py"),
)


def scenario_files(scenario: Scenario, desc, backends=("c", "python")) -> dict[str, str]:
    """``{relative path: text}`` of the scenario's generated reference and loop (C and Python)."""
    from amgen.codegen.templating import environment

    env = environment()
    files = {}
    contexts = {b: scenario_context(scenario, desc, b) for b in backends}
    for template, backend, target in SCENARIO_FILES:
        if backend not in backends:
            continue
        context = contexts[backend]
        files[target.format(sid=context["sid"])] = env.get_template(template).render(
            template=template, **context
        )
    return files
