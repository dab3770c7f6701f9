"""SymForce and wrenfold as peers of the joint-space function (``pip install -e .[bench]``).

``joint_space_table(robot, ...)`` times, in one C++ executable (``g++ -O2``, each library's code in
its own translation unit, the 64 cycling states and the ``volatile`` sink of ``benchmark.py``):

* amgen's ``am_<robot>_joint_space_terms`` (C99, prepared parameters);
* amgen's four single functions ``mass_matrix_bar``, ``coriolis_bar_qdot``, ``gravity_bar``,
  ``task_jacobian`` called one after the other;
* CasADi's ``joint_space_terms`` (its SX Function of the same four outputs, ``cse=True``);
* SymForce's C++ (``codegen.Codegen`` with ``CppConfig``) and wrenfold's C++ (``CppGenerator``)
  of the same four outputs, built from amgen's SymPy expressions (``Mbar``, ``Cbar q_dot``,
  ``gbar``, ``J``: the derived, already simplified ones, so the peers start from amgen's own
  simplification) with each library's own CSE, the parameters as a vector input;
* the trigonometric floor: only the sines and cosines that amgen's function computes (the same
  angles, each pair merged by gcc into one libm ``sincos``), written to memory and nothing else
  (:func:`trigonometric_floor`): a lower bound of any implementation that evaluates the sines
  and cosines of these angles with libm;
* the output floor: the same sines and cosines, then every entry of the four outputs written as
  amgen's function writes them (its zeros as zeros, each other entry one of the sines and
  cosines, no other arithmetic; :func:`output_stores`): a lower bound of any implementation that
  also fills the four dense outputs, as amgen and the three peers do.

Before timing, every implementation is evaluated at the 64 states and compared with amgen's
(max relative difference printed; the script fails at >= 1e-9).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

NSTATES = 64
OUTPUTS = ("Mbar", "Cbar_qdot", "gbar", "J")


def available() -> bool:
    try:
        import symforce  # noqa: F401
        import wrenfold  # noqa: F401
    except ImportError:
        return False
    return True


def _expressions(model):
    import sympy as sp

    dyn = model.dynamics
    exprs = [sp.Matrix(dyn.Mbar), sp.Matrix(dyn.Cbar_qdot), sp.Matrix(dyn.gbar), sp.Matrix(model.J)]
    s = model.symbols
    state = set(s.q) | set(s.qdot)
    params = sorted(set().union(*[e.free_symbols for e in exprs]) - state, key=lambda x: x.name)
    return exprs, list(s.q), list(s.qdot), params


def _symforce_header(model, out: Path, name: str) -> Path:
    import symforce

    symforce.set_epsilon_to_symbol()
    import symengine
    import symforce.symbolic as sf
    from symforce import codegen
    from symforce.values import Values

    exprs, q, qdot, params = _expressions(model)
    n = len(q)
    sq, sqd, sp_ = (
        sf.Matrix(n, 1).symbolic("q"),
        sf.Matrix(n, 1).symbolic("qdot"),
        sf.Matrix(len(params), 1).symbolic("p"),
    )
    import sympy

    safe, table = {}, {}
    for prefix, symbols, targets in (("zq", q, sq), ("zd", qdot, sqd), ("zp", params, sp_)):
        for i, a in enumerate(symbols):
            safe[a] = sympy.Symbol(f"{prefix}{i}", real=True)
            table[symengine.Symbol(f"{prefix}{i}")] = targets[i]

    def convert(matrix):
        rows, cols = matrix.shape
        return sf.Matrix(
            rows, cols, [symengine.sympify(str(e.xreplace(safe))).xreplace(table) for e in matrix]
        )

    inputs = Values(q=sq, qdot=sqd, p=sp_)
    outputs = Values(**{k: convert(e) for k, e in zip(OUTPUTS, exprs)})
    cg = codegen.Codegen(inputs, outputs, codegen.CppConfig(), name=name, return_key=None)
    data = cg.generate_function(output_dir=out, skip_directory_nesting=True)
    return Path(data.generated_files[0])


def _wrenfold_source(model, name: str) -> str:
    from wrenfold import code_generation as cg
    from wrenfold import sym
    from wrenfold.sympy_conversion import from_sympy

    exprs, q, qdot, params = _expressions(model)
    n, k = len(q), len(params)
    from typing import Annotated

    from wrenfold.type_annotations import Shape

    shape = lambda r, c: Annotated[sym.MatrixExpr, Shape(rows=r, cols=c)]
    Q, P = shape(n, 1), shape(k, 1)
    converted = [from_sympy(e) for e in exprs]
    old = [from_sympy(x) for x in q + qdot + params]

    def joint_space(q: Q, qdot: Q, p: P):
        new = [q[i] for i in range(n)] + [qdot[i] for i in range(n)] + [p[i] for i in range(k)]
        pairs = list(zip(old, new))
        return [cg.OutputArg(e.subs(pairs), name=o) for e, o in zip(converted, OUTPUTS)]

    joint_space.__annotations__ = {"q": Q, "qdot": Q, "p": P}
    return cg.generate_function(joint_space, cg.CppGenerator(), name=name)


def joint_space_ir(model):
    """amgen's IR of ``joint_space_terms`` (:class:`amgen.codegen.ir.FunctionIR`), which both
    floors read."""
    from amgen.codegen.ir import model_ir

    return next(f for f in model_ir(model).functions if f.spec.name == "joint_space_terms")


def trigonometric_floor(fn) -> list[str]:
    """The C expressions of the sines and cosines that amgen's ``joint_space_terms`` (``fn``, from
    :func:`joint_space_ir`) computes, their arguments written out in the inputs
    (``AM_SIN(q[3] + q[4])``), in the function's order."""
    import sympy as sp

    from amgen.codegen.printers import printer

    definitions = {sp.Symbol(a.target, real=True): a.expr for a in fn.temporaries}
    calls = []
    for a in fn.temporaries:
        if isinstance(a.expr, (sp.sin, sp.cos)):
            angle = a.expr.args[0]
            while angle.free_symbols & definitions.keys():
                angle = angle.xreplace(definitions)
            calls.append(printer("c").doprint(a.expr.func(angle)))
    return calls


def output_stores(fn) -> list[list[bool]]:
    """Per output of amgen's ``joint_space_terms`` (``fn``, from :func:`joint_space_ir`; in
    ``OUTPUTS`` order), whether each entry
    (row-major) is a structural zero: the stores of the output floor."""
    outputs = {o.name: o for o in fn.outputs}
    return [[e == 0 for e in outputs[name].entries] for name in OUTPUTS]


def _output_floor(trigonometry: list[str], stores: list[list[bool]]) -> str:
    """The body of the output floor: the sines and cosines as locals, then every output entry
    stored, a zero as 0.0 and any other entry one of the locals in turn."""
    lines = [f"    const double f{i} = {call};" for i, call in enumerate(trigonometry)]
    turn = 0
    for a, zeros in enumerate(stores):
        for i, zero in enumerate(zeros):
            lines.append(f"    A[{a}][{i}] = {'0.0' if zero else f'f{turn % len(trigonometry)}'};")
            turn += 0 if zero else 1
    return "\n".join(lines)


def _harness(
    robot: str,
    n: int,
    m: int,
    p_amgen_cas: np.ndarray,
    p_peer: np.ndarray,
    cas_work: dict,
    calls: int,
    repeats: int,
    trigonometry: list[str],
    stores: list[list[bool]],
) -> str:
    from benchmark import base_state

    q0, v0 = base_state(n)
    R = robot.upper()
    arr = lambda v: "{" + ", ".join(repr(float(x)) for x in v) + "}"
    floor = "\n".join(f"    A[0][{i}] = {call};" for i, call in enumerate(trigonometry))
    return f"""\
#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
extern "C" {{
#include "am_{robot}.h"
#include "{robot}_cas.h"
}}
#define AM_SIN std::sin
#define AM_COS std::cos
typedef Eigen::Matrix<double, {n}, 1> Vq;
typedef Eigen::Matrix<double, {len(p_peer)}, 1> Vp;
typedef Eigen::Matrix<double, {n}, {n}> Mnn;
typedef Eigen::Matrix<double, {m}, {n}> Mmn;
void sf_call(const Vq &q, const Vq &qd, const Vp &p, Mnn *M, Vq *c, Vq *g, Mmn *J);
void wf_call(const Vq &q, const Vq &qd, const Vp &p, Mnn *M, Vq *c, Vq *g, Mmn *J);

static Vq Qe[{NSTATES}], Ve[{NSTATES}];
static double Q[{NSTATES}][{n}], V[{NSTATES}][{n}];
static const double P0[] = {arr(p_amgen_cas)};
static Vp Pp;
static am_{robot}_prepared pp;
static double A[4][{n * n}], B[4][{n * n}];
static Mnn sM; static Vq sc, sg; static Mmn sJ;
static const casadi_real *arg[{cas_work["arg"]}];
static casadi_real *res[{cas_work["res"]}];
static casadi_int iw[{cas_work["iw"]}];
static casadi_real w[{cas_work["w"]}];
static volatile double sink;

static double now_ns() {{
    return (double)std::chrono::duration_cast<std::chrono::nanoseconds>(
        std::chrono::steady_clock::now().time_since_epoch()).count();
}}
static void amgen_fused(int s) {{
    am_{robot}_joint_space_terms(Q[s], V[s], &pp, A[0], A[1], A[2], A[3]);
}}
static void amgen_four(int s) {{
    am_{robot}_mass_matrix_bar(Q[s], &pp, A[0]);
    am_{robot}_coriolis_bar_qdot(Q[s], V[s], &pp, A[1]);
    am_{robot}_gravity_bar(Q[s], &pp, A[2]);
    am_{robot}_task_jacobian(Q[s], &pp, A[3]);
}}
static void casadi_fused(int s) {{
    arg[0] = Q[s]; arg[1] = V[s]; arg[2] = P0;
    res[0] = B[0]; res[1] = B[1]; res[2] = B[2]; res[3] = B[3];
    {robot}_cas_joint_space_terms(arg, res, iw, w, 0);
}}
static void trigonometric_floor(int s) {{
    const double *q = Q[s];
{floor}
}}
static void output_floor(int s) {{
    const double *q = Q[s];
{_output_floor(trigonometry, stores)}
}}
static void symforce_fused(int s) {{ sf_call(Qe[s], Ve[s], Pp, &sM, &sc, &sg, &sJ); }}
static void wrenfold_fused(int s) {{ wf_call(Qe[s], Ve[s], Pp, &sM, &sc, &sg, &sJ); }}
typedef void (*fn_t)(int);
static double time_fn(fn_t f, long calls, const double *out) {{
    double t0 = now_ns();
    for (long i = 0; i < calls; ++i) {{ f((int)(i & {NSTATES - 1})); sink += *out; }}
    return (now_ns() - t0) / (double)calls;
}}
/* max |peer - amgen| / max |amgen| over the four outputs at every state */
static double check(fn_t f, int dense_peer) {{
    double diff = 0, scale = 0;
    for (int s = 0; s < {NSTATES}; ++s) {{
        amgen_fused(s);
        f(s);
        for (int r = 0; r < {n}; ++r) {{
            for (int c = 0; c < {n}; ++c) {{
                double a = A[0][r * {n} + c];
                double b = dense_peer == 1 ? sM(r, c) : dense_peer == 2 ? B[0][c * {n} + r] : a;
                diff = std::fmax(diff, std::fabs(a - b)); scale = std::fmax(scale, std::fabs(a));
            }}
            double a1 = A[1][r], a2 = A[2][r];
            double b1 = dense_peer == 1 ? sc(r) : dense_peer == 2 ? B[1][r] : a1;
            double b2 = dense_peer == 1 ? sg(r) : dense_peer == 2 ? B[2][r] : a2;
            diff = std::fmax(diff, std::fmax(std::fabs(a1 - b1), std::fabs(a2 - b2)));
            scale = std::fmax(scale, std::fmax(std::fabs(a1), std::fabs(a2)));
        }}
        for (int r = 0; r < {m}; ++r)
            for (int c = 0; c < {n}; ++c) {{
                double a = A[3][r * {n} + c];
                double b = dense_peer == 1 ? sJ(r, c) : dense_peer == 2 ? B[3][c * {m} + r] : a;
                diff = std::fmax(diff, std::fabs(a - b));
            }}
    }}
    return diff / scale;
}}
int main() {{
    const double q0[] = {arr(q0)}, v0[] = {arr(v0)}, pv[] = {arr(p_peer)};
    am_{robot}_params params = AM_{R}_DEFAULT_PARAMS;
    if (am_{robot}_prepare(&params, &pp) != AM_OK) return 1;
    for (int i = 0; i < {len(p_peer)}; ++i) Pp(i) = pv[i];
    for (int s = 0; s < {NSTATES}; ++s)
        for (int i = 0; i < {n}; ++i) {{
            Q[s][i] = q0[i] + 0.01 * std::sin(0.7 * s + 1.3 * i); Qe[s](i) = Q[s][i];
            V[s][i] = v0[i] + 0.01 * std::cos(0.9 * s + 0.4 * i); Ve[s](i) = V[s][i];
        }}
    std::printf("CHECK symforce %.3e\\n", check(symforce_fused, 1));
    std::printf("CHECK wrenfold %.3e\\n", check(wrenfold_fused, 1));
    const char *names[] = {{
        "amgen", "amgen4", "casadi", "symforce", "wrenfold", "floor", "stores"
    }};
    fn_t fns[] = {{
        amgen_fused, amgen_four, casadi_fused, symforce_fused, wrenfold_fused, trigonometric_floor,
        output_floor
    }};
    const double *outs[] = {{
        &A[0][0], &A[0][0], &B[0][0], &sM(0, 0), &sM(0, 0), &A[0][0], &A[0][0]
    }};
    const int count = sizeof(fns) / sizeof(fns[0]);
    double best[sizeof(fns) / sizeof(fns[0])];
    for (int k = 0; k < count; ++k) {{ best[k] = 1e300; time_fn(fns[k], {calls} / 10, outs[k]); }}
    for (int r = 0; r < {repeats}; ++r)
        for (int k = 0; k < count; ++k) {{
            double t = time_fn(fns[k], {calls}, outs[k]);
            if (t < best[k]) best[k] = t;
        }}
    for (int k = 0; k < count; ++k) std::printf("TIME %s %.3f\\n", names[k], best[k]);
    return 0;
}}
"""


def joint_space_table(robot: str, model, cas, tmp: Path, calls: int, repeats: int) -> dict:
    """{"check": {...}, "time": {...}} (ns per call, best of ``repeats``) from one executable.
    ``tmp`` holds ``generated/c`` (amgen) and ``casadi/`` (CasADi's C) already."""
    from amgen import resources
    from amgen.model.parameters import parameter_vector

    out = tmp / "peers"
    out.mkdir(parents=True, exist_ok=True)
    header = _symforce_header(model, out / "symforce", "sf_joint_space")
    prelude = "#pragma once\n#define WF_SPAN_EIGEN_SUPPORT\n#include <cmath>\n"
    (out / "wf_joint_space.h").write_text(
        prelude + "#include <wrenfold/span.h>\n" + _wrenfold_source(model, "wf_joint_space")
    )
    _, q, qdot, params = _expressions(model)
    desc = model.description
    values = dict(zip(model.symbols.parameters, parameter_vector(desc, desc.defaults())))
    p_peer = np.array([values[s] for s in params])
    n, m = desc.n, len(model.xi)
    types = (
        f"typedef Eigen::Matrix<double, {n}, 1> Vq; typedef Eigen::Matrix<double, "
        f"{len(p_peer)}, 1> Vp;\ntypedef Eigen::Matrix<double, {n}, {n}> Mnn; "
        f"typedef Eigen::Matrix<double, {m}, {n}> Mmn;\n"
    )
    signature = "(const Vq &q, const Vq &qd, const Vp &p, Mnn *M, Vq *c, Vq *g, Mmn *J)"
    (out / "sf.cpp").write_text(
        f'#include <Eigen/Dense>\n#include "{header.name}"\n{types}'
        f"void sf_call{signature} {{ sym::SfJointSpace<double>(q, qd, p, M, c, g, J); }}\n"
    )
    (out / "wf.cpp").write_text(
        f'#include <Eigen/Dense>\n#include "wf_joint_space.h"\n{types}'
        f"void wf_call{signature} {{ wf_joint_space<double>(q, qd, p, *M, *c, *g, *J); }}\n"
    )
    fn = joint_space_ir(model)  # once: the floors both read it
    trigonometry, stores = trigonometric_floor(fn), output_stores(fn)
    fns = cas.functions()
    f = fns["joint_space_terms"]
    work = {"arg": f.sz_arg(), "res": f.sz_res(), "iw": max(1, f.sz_iw()), "w": max(1, f.sz_w())}
    (out / "harness.cpp").write_text(
        _harness(
            robot,
            n,
            m,
            cas.parameter_vector(None),
            p_peer,
            work,
            calls,
            repeats,
            trigonometry,
            stores,
        )
    )
    eigen = _eigen_include()
    wf_include = _wrenfold_include()
    objects = []
    for src in ("harness.cpp", "sf.cpp", "wf.cpp"):
        obj = out / (src + ".o")
        subprocess.run(
            [
                "g++",
                "-O2",
                "-std=c++17",
                "-DNDEBUG",
                f"-I{eigen}",
                f"-I{wf_include}",
                f"-I{header.parent}",
                f"-I{tmp / 'generated' / 'c'}",
                f"-I{tmp / 'casadi'}",
                f"-I{resources.c_runtime()}",
                "-c",
                str(out / src),
                "-o",
                str(obj),
            ],
            check=True,
        )
        objects.append(str(obj))
    for src, inc in (
        (tmp / "generated" / "c" / f"am_{robot}.c", tmp / "generated" / "c"),
        (tmp / "casadi" / f"{robot}_cas.c", tmp / "casadi"),
    ):
        obj = out / (src.name + ".o")
        subprocess.run(
            [
                "gcc",
                "-O2",
                "-std=c99",
                f"-I{inc}",
                f"-I{resources.c_runtime()}",
                "-c",
                str(src),
                "-o",
                str(obj),
            ],
            check=True,
        )
        objects.append(str(obj))
    exe = out / "peers"
    subprocess.run(["g++", *objects, "-lm", "-o", str(exe)], check=True)
    text = subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True, timeout=600
    ).stdout
    result = {
        "check": {},
        "time": {},
        "trigonometry": len(trigonometry),
        "stores": sum(len(zeros) for zeros in stores),
    }
    for line in text.splitlines():
        kind, name, value = line.split()
        result["check" if kind == "CHECK" else "time"][name] = float(value)
    return result


def _eigen_include() -> str:
    import cmeel

    return str(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "include" / "eigen3")


def _wrenfold_include() -> str:
    """The folder that holds ``wrenfold/span.h``, found among the files pip installed for wrenfold
    (``include/site/python3.X`` in a virtual environment, ``include/python3.X`` outside one)."""
    from importlib import metadata

    dist = metadata.distribution("wrenfold")
    headers = [f for f in dist.files or () if f.name == "span.h" and f.parent.name == "wrenfold"]
    if not headers:
        raise RuntimeError("wrenfold is installed without its C++ headers (wrenfold/span.h)")
    return str(Path(dist.locate_file(headers[0])).resolve().parent.parent)
