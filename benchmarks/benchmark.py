"""Side-by-side timing of the amgen-generated model code against CasADi and SymPy.

Run from the project root::

    python benchmarks/benchmark.py [--robot paper] [--calls N] [--repeats R] [--py-calls N]
                                   [--workdir DIR]   # keep the generated harness and sources
                                   [--no-scaling]    # skip the chain-arm table (minutes)
                                   [--no-generation-time]  # skip timing `amgen generate`

What is measured (one run, everything regenerated into a temporary directory):

1. **C, amgen vs CasADi.** The amgen C99 tree (``render_tree``) and the CasADi C file
   (``amgen.checks.casadi_model.generate_c``, SX Functions with ``cse=True``) are compiled together
   with
   one generated harness, ``gcc -O2 -std=c99 ... -lm`` (same compiler, same flags). For every
   function the harness times ``--calls`` consecutive calls with ``clock_gettime(CLOCK_MONOTONIC)``
   and keeps the best of ``--repeats`` repeats; the repeats of all functions and of both
   implementations are interleaved so that clock-frequency drift hits both alike. The input state
   cycles through 64 slightly different states (one table index per call) and one output entry
   per call is added to a ``volatile`` sink, so no call can be hoisted or dropped (the model code
   also lives in other translation units, and there is no LTO). The ns/call include the loop and
   the sink (the empty loop is timed and printed too).
   Calling conventions are each library's own: amgen takes a prepared parameter struct (the
   parameter-only subexpressions are computed once, by ``am_<robot>_prepare``, outside the loop)
   and writes dense row-major arrays; CasADi takes the raw parameter vector ``p`` through its
   ``arg/res/iw/w`` interface and writes only the structural nonzeros (column-major).
   Before timing, the harness evaluates both at all 64 states, scatters CasADi's sparse outputs
   into dense row-major arrays and prints the max abs difference and the relative one
   (``max|a - c| / max|a|`` over the function's outputs). The script exits with status 1 if a
   relative difference reaches 1e-9 (a correctness check; timings are never asserted).
   **Forward dynamics** (eq. 49 solved for mu_dot at a command mu_ref that cycles like the
   state): amgen's ``forward_dynamics`` (the unrolled sparse LDL^T) against amgen's
   ``fused_terms`` (M, C mu, g; what the plant did before) and against its three functions
   ``mass_matrix``, ``coriolis_mu``, ``gravity``, each followed by the runtime's
   ``am_cholesky_solve`` of Gp M, and against CasADi's generated C of the same quantity in each
   documented way of writing a linear solve that code-generates (SX ``solve`` of M, SX
   ``solve`` of the symmetric Gp M, MX ``solve`` with the ``qr`` and the ``ldl`` linear-solver
   plugins over the SX Gp M and right-hand side); the fastest CasADi variant is the peer.
   All are checked against amgen's output at the 64 states before timing.
2. **Python.** ``sympy.lambdify(..., "numpy")`` of the same SymPy expressions
   (``derive_model``: ``dynamics.Mbar``, ``dynamics.Cbar_qdot``, ``dynamics.gbar``, ``J``,
   ``reference.M/C/g``; fused: ``xi, J, M, C_mu, g, T mu``) with the parameter values as
   arguments, and the generated numpy module ``python/am_<robot>.py`` (``prepare()`` once). Best
   of ``--repeats`` loops of ``--py-calls`` calls at one state; the lambdified and the module
   outputs are compared (max relative difference).
3. **Generation time.** ``generate_tree`` of every bundled robot (what ``amgen generate`` runs: one
   process per robot, 2 workers) in a fresh
   interpreter: the wall time of the whole subprocess and, measured inside it, of the imports
   and of derivation + rendering.
4. **Cost growth with the robot's size** (``benchmarks/scaling.py``, skipped with
   ``--no-scaling``): chain arms of 2..7 joints through ``amgen generate``, seconds, op counts
   of ``fused_terms`` next to CasADi's from the energies, peak memory.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

NSTATES = 64  # states the C harness cycles through (a power of two: index = i & (NSTATES-1))
REL_TOL = 1e-9
Q0 = [0.3, -0.2, 1.0, 0.4, 0.2, -0.5, 0.7]  # base state; extended with 0.1 for longer arms
V0 = [0.5, -0.3, 0.2, 0.1, 0.4, -0.6, 0.3]


# --------------------------------------------------------------------------------------------
# The compared functions


@dataclass(frozen=True)
class Bench:
    """One compared function: amgen name, CasADi name, second input and outputs."""

    label: str
    amgen: str  # amgen C / Python function name without the robot prefix
    casadi: str  # key of CasadiModel.functions()
    velocity: str | None  # None, "qdot" or "mu": the second input besides q
    outputs: tuple[str, ...]  # output shapes, as keys of shapes(): "n", "m", "nn", "mn"


BENCHES = (
    Bench("Mbar", "mass_matrix_bar", "mass_matrix_bar", None, ("nn",)),
    Bench("Cbar*q_dot", "coriolis_bar_qdot", "coriolis_bar_qdot", "qdot", ("n",)),
    Bench("gbar", "gravity_bar", "gravity_bar", None, ("n",)),
    Bench("J", "task_jacobian", "task_jacobian", None, ("mn",)),
    Bench("M", "mass_matrix", "mass_matrix", None, ("nn",)),
    Bench("C", "coriolis_matrix", "coriolis_matrix", "mu", ("nn",)),
    Bench("g", "gravity", "gravity", None, ("n",)),
    Bench("fused", "fused_terms", "fused_terms", "mu", ("m", "mn", "nn", "n", "n", "n")),
    Bench("joint-space", "joint_space_terms", "joint_space_terms", "qdot", ("nn", "n", "n", "mn")),
)


def shapes(n: int, m: int) -> dict[str, tuple[int, int]]:
    return {"n": (n, 1), "m": (m, 1), "nn": (n, n), "mn": (m, n)}


def base_state(n: int) -> tuple[list[float], list[float]]:
    pad = max(0, n - len(Q0))
    return (Q0 + [0.1] * pad)[:n], (V0 + [0.1] * pad)[:n]


# --------------------------------------------------------------------------------------------
# Code generation into the temporary directory


def generate_amgen(robot: str, out: Path):
    """The amgen tree (C and Python) for one robot; returns the RobotModel."""
    from amgen.derive import derive_model

    from amgen.codegen.emit import render_tree, write_tree

    model = derive_model(robot)
    write_tree(render_tree([model]), str(out))
    return model


def generate_casadi(robot: str, out: Path):
    """CasADi's C file for one robot; returns (CasadiModel, seconds to build and generate)."""
    from amgen.checks.casadi_model import CasadiModel, generate_c
    from amgen.model.description import load_description

    t0 = time.perf_counter()
    cas = CasadiModel(load_description(robot))
    generate_c(cas, out, f"{robot}_cas_")
    return cas, time.perf_counter() - t0


def casadi_forward_dynamics(cas, out: Path, robot: str) -> dict:
    """CasADi's C of mu_dot (eq. 49) in each documented way of writing the solve that
    code-generates, into ``out/<robot>_casfd.c``; returns {label: Function}, the C symbol is the
    Function's name. Inputs (q, mu, mu_ref, p): the manifest's function's plus p."""
    import casadi as ca

    from amgen.checks.casadi_model import CODEGEN_OPTIONS, FUNCTION_OPTIONS

    gp = cas.p[-3 * cas.n : -2 * cas.n]  # the parameter vector ends with Gp, Gb, Gd
    A = ca.diag(gp) @ cas.M  # symmetric positive definite
    b = gp * (cas.mu_ref - cas.C @ cas.mu - cas.g)
    inputs = [cas.q, cas.mu, cas.mu_ref, cas.p]
    system = ca.Function("system", inputs, [A, b], FUNCTION_OPTIONS)
    mx = [ca.MX.sym(f"x{i}", x.sparsity()) for i, x in enumerate(inputs)]
    A_mx, b_mx = system(*mx)
    prefix = f"{robot}_casfd_"
    variants = {
        "SX solve(M, b)": ca.Function(prefix + "sx_m", inputs, [cas.mu_dot], FUNCTION_OPTIONS),
        "SX solve(Gp M, Gp b)": ca.Function(
            prefix + "sx_gpm", inputs, [ca.solve(A, b)], FUNCTION_OPTIONS
        ),
        "MX solve, qr plugin": ca.Function(prefix + "mx_qr", mx, [ca.solve(A_mx, b_mx, "qr", {})]),
        "MX solve, ldl plugin": ca.Function(
            prefix + "mx_ldl", mx, [ca.solve(A_mx, b_mx, "ldl", {})]
        ),
    }
    gen = ca.CodeGenerator(f"{robot}_casfd.c", CODEGEN_OPTIONS)
    for f in variants.values():
        gen.add(f)
    gen.generate(str(out) + "/")
    return variants


# --------------------------------------------------------------------------------------------
# The C harness


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _harness_prelude(robot: str, n: int, p: np.ndarray, buf: int, work: dict) -> str:
    q0, v0 = base_state(n)
    R = robot.upper()
    return f"""\
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "am_{robot}.h"
#include "am_linalg.h"
#include "{robot}_cas.h"
#include "{robot}_casfd.h"

#define NQ {n}
#define NSTATES {NSTATES}
#define NOUT 6
#define BUF {buf}

static const double Q0[NQ] = {_c_array(q0)};
static const double V0[NQ] = {_c_array(v0)};
static const casadi_real P[{len(p)}] = {_c_array(p)};
static double Q[NSTATES][NQ], V[NSTATES][NQ], R[NSTATES][NQ]; /* R: commands mu_ref */
static am_{robot}_prepared pp;
static double A[NOUT][BUF], B[NOUT][BUF], D[BUF]; /* amgen out, CasADi out, densified */
static const casadi_real *arg[{work["arg"]}];
static casadi_real *res[{work["res"]}];
static casadi_int iw[{work["iw"]}];
static casadi_real w[{work["w"]}];
static volatile double sink;

static double now_ns(void)
{{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}}

static void setup(void)
{{
    am_{robot}_params params = AM_{R}_DEFAULT_PARAMS;
    int s, i;
    if (am_{robot}_prepare(&params, &pp) != AM_OK) {{
        fprintf(stderr, "prepare failed\\n");
        exit(1);
    }}
    for (s = 0; s < NSTATES; ++s)
        for (i = 0; i < NQ; ++i) {{
            Q[s][i] = Q0[i] + 0.01 * sin(0.7 * s + 1.3 * i);
            V[s][i] = V0[i] + 0.01 * cos(0.9 * s + 0.4 * i);
            R[s][i] = 0.5 * V0[i] + 0.01 * sin(0.5 * s + 0.8 * i);
        }}
}}

/* CasADi's column-major nonzeros -> dense row-major D. Sparsity: {{nrow, ncol, colind[ncol+1],
 * row[nnz]}}, or {{nrow, ncol, 1}} for a dense pattern (a real colind starts with 0). */
static void densify(const casadi_int *sp, const double *nz)
{{
    casadi_int nrow = sp[0], ncol = sp[1], r, c, k;
    const casadi_int *colind = sp + 2, *row = sp + 3 + ncol;
    if (sp[2] == 1) {{
        for (c = 0; c < ncol; ++c)
            for (r = 0; r < nrow; ++r) D[r * ncol + c] = nz[c * nrow + r];
        return;
    }}
    for (k = 0; k < nrow * ncol; ++k) D[k] = 0.0;
    for (c = 0; c < ncol; ++c)
        for (k = colind[c]; k < colind[c + 1]; ++k) D[row[k] * ncol + c] = nz[k];
}}

static double time_empty(long n)
{{
    long i;
    double t0 = now_ns();
    for (i = 0; i < n; ++i) sink += Q[i & (NSTATES - 1)][0];
    return (now_ns() - t0) / (double)n;
}}
"""


def _c_calls(robot: str, b: Bench, cas_fn) -> tuple[str, str]:
    """Statement bodies calling amgen and CasADi at state index ``s`` into A and B."""
    v = ", V[s]" if b.velocity else ""
    outs = ", ".join(f"A[{i}]" for i in range(len(b.outputs)))
    amgen = f"am_{robot}_{b.amgen}(Q[s]{v}, &pp, {outs});"
    lines = ["arg[0] = Q[s];"]
    if b.velocity:
        lines.append("arg[1] = V[s];")
    lines.append(f"arg[{cas_fn.n_in() - 1}] = P;")
    lines += [f"res[{i}] = B[{i}];" for i in range(len(b.outputs))]
    lines.append(f"{robot}_cas_{b.casadi}(arg, res, iw, w, 0);")
    return amgen, " ".join(lines)


def _c_bench(robot: str, b: Bench, cas_fn, n: int, m: int) -> str:
    """call/time/check functions of one compared function."""
    amgen, casadi = _c_calls(robot, b, cas_fn)
    sizes = [r * c for r, c in (shapes(n, m)[o] for o in b.outputs)]
    name = b.amgen
    code = f"""
static void amgen_{name}(int s) {{ {amgen} }}
static void casadi_{name}(int s) {{ {casadi} }}
static double time_amgen_{name}(long n)
{{
    long i;
    double t0 = now_ns();
    for (i = 0; i < n; ++i) {{ amgen_{name}((int)(i & (NSTATES - 1))); sink += A[0][0]; }}
    return (now_ns() - t0) / (double)n;
}}
static double time_casadi_{name}(long n)
{{
    long i;
    double t0 = now_ns();
    for (i = 0; i < n; ++i) {{ casadi_{name}((int)(i & (NSTATES - 1))); sink += B[0][0]; }}
    return (now_ns() - t0) / (double)n;
}}
static void check_{name}(void)
{{
    static const int size[] = {{{", ".join(map(str, sizes))}}};
    double diff = 0.0, scale = 0.0;
    int s, o, k;
    for (s = 0; s < NSTATES; ++s) {{
        amgen_{name}(s);
        casadi_{name}(s);
        for (o = 0; o < {len(sizes)}; ++o) {{
            densify({robot}_cas_{b.casadi}_sparsity_out(o), B[o]);
            for (k = 0; k < size[o]; ++k) {{
                double d = fabs(A[o][k] - D[k]);
                if (d > diff || d != d) diff = d;
                if (fabs(A[o][k]) > scale) scale = fabs(A[o][k]);
            }}
        }}
    }}
    printf("CHECK %s %.3e %.3e\\n", "{b.label}", diff, scale > 0.0 ? diff / scale : diff);
}}
"""
    return code


def _fd_contenders(robot: str, variants: dict) -> list[tuple[str, str]]:
    """(label, statements at state s writing mu_dot into F[i]) of every forward-dynamics
    contender: amgen's function, amgen's M, C mu, g + the runtime's Cholesky, CasADi's variants."""

    def cholesky(k: int, terms: str) -> str:
        """M, C mu, g by ``terms``, then (Gp M) F[k] = Gp (mu_ref - C mu - g) by Cholesky."""
        return (
            f"double M[NQ * NQ], C_mu[NQ], g[NQ]; int i, j; {terms} for (i = 0; i < NQ; ++i) "
            f"{{ F[{k}][i] = pp.params.Gp[i] * (R[s][i] - C_mu[i] - g[i]); "
            "for (j = 0; j < NQ; ++j) M[i * NQ + j] *= pp.params.Gp[i]; } "
            f"am_cholesky_solve(NQ, M, F[{k}]);"
        )

    separate = (
        f"am_{robot}_mass_matrix(Q[s], &pp, M); am_{robot}_coriolis_mu(Q[s], V[s], &pp, C_mu); "
        f"am_{robot}_gravity(Q[s], &pp, g);"
    )
    out = [
        ("amgen forward_dynamics", f"am_{robot}_forward_dynamics(Q[s], V[s], R[s], &pp, F[0]);"),
        (
            "amgen fused_terms (M, C mu, g) + am_cholesky_solve",
            cholesky(1, f"am_{robot}_fused_terms(Q[s], V[s], &pp, 0, 0, M, C_mu, g, 0);"),
        ),
        ("amgen mass_matrix, coriolis_mu, gravity + am_cholesky_solve", cholesky(2, separate)),
    ]
    for i, (label, f) in enumerate(variants.items(), start=len(out)):
        out.append(
            (
                f"CasADi {label}",
                "arg[0] = Q[s]; arg[1] = V[s]; arg[2] = R[s]; arg[3] = P; "
                f"res[0] = F[{i}]; {f.name()}(arg, res, iw, w, 0);",
            )
        )
    return out


def _fd_code(contenders) -> str:
    """call/time/check functions of the forward-dynamics contenders (checked against F[0])."""
    code = f"\nstatic double F[{len(contenders)}][NQ];\n"
    for i, (_, body) in enumerate(contenders):
        code += f"""
static void fd_{i}(int s) {{ {body} }}
static double time_fd_{i}(long n)
{{
    long i;
    double t0 = now_ns();
    for (i = 0; i < n; ++i) {{ fd_{i}((int)(i & (NSTATES - 1))); sink += F[{i}][0]; }}
    return (now_ns() - t0) / (double)n;
}}
"""
    code += "static void check_fd(void)\n{\n    double diff, scale;\n    int s, k;\n"
    for i, (label, _) in enumerate(contenders):
        code += f"""    diff = 0.0;
    scale = 0.0;
    for (s = 0; s < NSTATES; ++s) {{
        fd_0(s);
        fd_{i}(s);
        for (k = 0; k < NQ; ++k) {{
            double d = fabs(F[0][k] - F[{i}][k]);
            if (d > diff || d != d) diff = d;
            if (fabs(F[0][k]) > scale) scale = fabs(F[0][k]);
        }}
    }}
    printf("FDCHECK %s|%.3e\\n", "{label}", scale > 0.0 ? diff / scale : diff);
"""
    return code + "}\n"


def _harness_main(benches, calls: int, repeats: int, contenders=()) -> str:
    names = [b.amgen for b in benches]
    checks = "\n".join(f"    check_{x}();" for x in names)
    warm = "\n".join(f"    time_amgen_{x}(warm); time_casadi_{x}(warm);" for x in names)
    timed = "\n".join(
        f"        t = time_amgen_{x}(calls); if (t < best[{i}][0]) best[{i}][0] = t;\n"
        f"        t = time_casadi_{x}(calls); if (t < best[{i}][1]) best[{i}][1] = t;"
        for i, x in enumerate(names)
    )
    report = "\n".join(
        f'    printf("TIME %s %.3f %.3f\\n", "{b.label}", best[{i}][0], best[{i}][1]);'
        for i, b in enumerate(benches)
    )
    k = len(contenders)
    timed += "".join(
        f"\n        t = time_fd_{i}(calls); if (t < fdbest[{i}]) fdbest[{i}] = t;" for i in range(k)
    )
    warm += "".join(f"\n    time_fd_{i}(warm);" for i in range(k))
    report += "".join(
        f'\n    printf("FDTIME %s|%.3f\\n", "{label}", fdbest[{i}]);'
        for i, (label, _) in enumerate(contenders)
    )
    return f"""
int main(void)
{{
    const long calls = {calls}, warm = calls / 10 + 1;
    double best[{len(names)}][2], fdbest[{max(k, 1)}], empty = 1e300, t;
    int r, i;
    setup();
{checks}
    check_fd();
    for (i = 0; i < {len(names)}; ++i) best[i][0] = best[i][1] = 1e300;
    for (i = 0; i < {max(k, 1)}; ++i) fdbest[i] = 1e300;
{warm}
    for (r = 0; r < {repeats}; ++r) {{
        t = time_empty(calls); if (t < empty) empty = t;
{timed}
    }}
{report}
    printf("EMPTY %.3f\\n", empty);
    return 0;
}}
"""


def write_harness(robot: str, cas, variants: dict, calls: int, repeats: int, out: Path) -> Path:
    fns = cas.functions()
    n, m = cas.n, cas.m
    p = cas.parameter_vector(None)
    every = list(fns.values()) + list(variants.values())
    work = {
        "arg": max(f.sz_arg() for f in every),
        "res": max(f.sz_res() for f in every),
        "iw": max(1, *(f.sz_iw() for f in every)),
        "w": max(1, *(f.sz_w() for f in every)),
    }
    buf = max(n * n, m * n)
    contenders = _fd_contenders(robot, variants)
    code = _harness_prelude(robot, n, p, buf, work)
    code += "".join(_c_bench(robot, b, fns[b.casadi], n, m) for b in BENCHES)
    code += _fd_code(contenders)
    code += _harness_main(BENCHES, calls, repeats, contenders)
    path = out / "harness.c"
    path.write_text(code)
    return path


def compile_and_run(robot: str, harness: Path, amgen_c: Path, casadi_c: Path, timeout: float):
    """gcc -O2 -std=c99 harness + both model files; returns (command, parsed output)."""
    exe = harness.with_suffix("")
    from amgen import resources

    cmd = [
        "gcc",
        "-O2",
        "-std=c99",
        f"-I{amgen_c}",
        f"-I{resources.c_runtime()}",
        f"-I{casadi_c}",
        str(harness),
        str(amgen_c / f"am_{robot}.c"),
        str(resources.c_runtime() / "am_linalg.c"),
        str(casadi_c / f"{robot}_cas.c"),
        str(casadi_c / f"{robot}_casfd.c"),
        "-lm",
        "-o",
        str(exe),
    ]
    subprocess.run(cmd, check=True)
    text = subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True, timeout=timeout
    ).stdout
    checks, times, empty = {}, {}, None
    fd = {}
    for line in text.splitlines():
        kind, _, rest_text = line.partition(" ")
        if kind in ("FDCHECK", "FDTIME"):
            label, value = rest_text.split("|")
            fd.setdefault(label, {})["rel" if kind == "FDCHECK" else "ns"] = float(value)
            continue
        rest = rest_text.split()
        if kind == "CHECK":
            checks[rest[0]] = (float(rest[1]), float(rest[2]))
        elif kind == "TIME":
            times[rest[0]] = (float(rest[1]), float(rest[2]))
        elif kind == "EMPTY":
            empty = float(rest[0])
    files = ["harness.c", f"am_{robot}.c", "am_linalg.c", f"{robot}_cas.c", f"{robot}_casfd.c"]
    return " ".join(["gcc", "-O2", "-std=c99", *files, "-lm"]), checks, times, empty, fd


# --------------------------------------------------------------------------------------------
# Python: lambdify and the generated module


def sympy_expressions(model, b: Bench):
    """The SymPy expressions of one compared function (a list for the fused one)."""
    import sympy as sp

    table = {
        "mass_matrix_bar": model.dynamics.Mbar,
        "coriolis_bar_qdot": model.dynamics.Cbar_qdot,
        "gravity_bar": model.dynamics.gbar,
        "task_jacobian": model.J,
        "mass_matrix": model.reference.M,
        "coriolis_matrix": model.reference.C,
        "gravity": model.reference.g,
        "fused_terms": [
            model.xi,
            model.J,
            model.reference.M,
            model.reference.C_mu,
            model.reference.g,
            model.T * sp.Matrix(model.symbols.mu),
        ],
        "joint_space_terms": [
            model.dynamics.Mbar,
            model.dynamics.Cbar_qdot,
            model.dynamics.gbar,
            model.J,
        ],
    }
    return table[b.amgen]


def lambdified(model, b: Bench):
    import sympy as sp

    s = model.symbols
    args = (s.q,) + ((getattr(s, b.velocity),) if b.velocity else ()) + (s.parameters,)
    return sp.lambdify(args, sympy_expressions(model, b), "numpy")


def load_module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def best_ns(fn, args, calls: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            fn(*args)
        best = min(best, (time.perf_counter_ns() - t0) / calls)
    return best


def _max_rel(a, b) -> float:
    a = [np.asarray(x, float).reshape(-1) for x in (a if isinstance(a, (list, tuple)) else [a])]
    b = [np.asarray(x, float).reshape(-1) for x in (b if isinstance(b, (list, tuple)) else [b])]
    diff = max(float(np.max(np.abs(x - y))) for x, y in zip(a, b))
    scale = max(float(np.max(np.abs(x))) for x in a)
    return diff / scale if scale else diff


def python_timings(model, mod, calls: int, repeats: int) -> dict[str, tuple[float, float, float]]:
    """label -> (module ns, lambdify ns, max rel diff), at the base state."""
    from amgen.model.parameters import parameter_vector

    desc = model.description
    p = parameter_vector(desc, desc.defaults())
    q, v = (np.array(x) for x in base_state(desc.n))
    pp = mod.prepare()
    out = {}
    for b in BENCHES:
        f_mod, f_lam = getattr(mod, b.amgen), lambdified(model, b)
        mod_args = (q, v, pp) if b.velocity else (q, pp)
        lam_args = (q, v, p) if b.velocity else (q, p)
        rel = _max_rel(f_mod(*mod_args), f_lam(*lam_args))
        out[b.label] = (
            best_ns(f_mod, mod_args, calls, repeats),
            best_ns(f_lam, lam_args, calls, repeats),
            rel,
        )
    return out


BATCH_FUNCTIONS = (
    "fused_terms",
    "joint_space_terms",
    "mass_matrix",
    "coriolis_mu",
    "task_jacobian",
)


def batch_timings(mod, n: int, count: int, repeats: int) -> dict[str, tuple[float, ...]]:
    """name -> (ns per state calling per state, ns per state in one batch call right after the
    per-state calls, in a batch call repeated right after the first, max abs diff) at ``count``
    random states (same states for all). The first batch call touches fresh memory, whose pages
    the kernel zeroes (a batch of 7 x 7 matrices: 3.9 MB); the repeated one reuses them, as a
    loop over batches does and as the per-state calls are measured."""
    from amgen.codegen.manifest import FUNCTIONS

    rng = np.random.default_rng(0)
    arrays = {
        "q": rng.uniform(-1.0, 1.0, (count, n)),
        "mu": rng.uniform(-1.0, 1.0, (count, n)),
        "qdot": rng.uniform(-1.0, 1.0, (count, n)),
    }
    pp = mod.prepare()
    out = {}
    for f in FUNCTIONS:
        if f.name not in BATCH_FUNCTIONS:
            continue
        fn, inputs = getattr(mod, f.name), [arrays[i] for i in f.inputs]
        rows = [[x[s] for x in inputs] for s in range(count)]
        per_state, batch, repeated = float("inf"), float("inf"), float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter_ns()
            single = [fn(*r, pp) for r in rows]
            per_state = min(per_state, (time.perf_counter_ns() - t0) / count)
            t0 = time.perf_counter_ns()
            batched = fn(*inputs, pp)
            batch = min(batch, (time.perf_counter_ns() - t0) / count)
            t0 = time.perf_counter_ns()
            fn(*inputs, pp)
            repeated = min(repeated, (time.perf_counter_ns() - t0) / count)
        if len(f.outputs) == 1:
            single, batched = [[x] for x in single], [batched]
        diff = max(
            float(np.max(np.abs(np.stack([s[i] for s in single]) - b)))
            for i, b in enumerate(batched)
        )
        out[f.name] = (per_state, batch, repeated, diff)
    return out


# --------------------------------------------------------------------------------------------
# Generation time in a fresh interpreter

_GENERATION_SCRIPT = """
import json, time
t0 = time.perf_counter()
from amgen.codegen.emit import generate_tree
from amgen.model.description import bundled_robots, load_description
t1 = time.perf_counter()
names = bundled_robots()
files = generate_tree([load_description(n) for n in names])  # what `amgen generate` runs
t2 = time.perf_counter()
print(json.dumps({"robots": names, "files": len(files), "imports": t1 - t0, "generate": t2 - t1}))
"""


def generation_time() -> dict:
    t0 = time.perf_counter()
    text = subprocess.run(
        [sys.executable, "-c", _GENERATION_SCRIPT], check=True, capture_output=True, text=True
    ).stdout
    result = json.loads(text.strip().splitlines()[-1])
    result["wall"] = time.perf_counter() - t0
    return result


# --------------------------------------------------------------------------------------------
# Report


def _fmt(ns: float) -> str:
    return f"{ns:,.0f}" if ns >= 100 else f"{ns:.1f}"


def markdown_table(checks, c_times, py_times) -> str:
    head = (
        "| function | amgen C [ns] | CasADi C [ns] | CasADi/amgen | C max abs diff | C max rel "
        "diff "
        "| amgen Python [ns] | lambdify [ns] | lambdify/amgen Py |"
    )
    rows = [head, "|" + "---|" * (head.count("|") - 1)]
    for b in BENCHES:
        a, c = c_times[b.label]
        dabs, drel = checks[b.label]
        pm, pl, _ = py_times[b.label]
        rows.append(
            f"| {b.label} | {_fmt(a)} | {_fmt(c)} | {c / a:.2f} | {dabs:.1e} | {drel:.1e} "
            f"| {_fmt(pm)} | {_fmt(pl)} | {pl / pm:.2f} |"
        )
    return "\n".join(rows)


def fd_table(fd) -> str:
    """Forward dynamics (eq. 49 solved for mu_dot): every contender, ratio to amgen's function."""
    ours = fd["amgen forward_dynamics"]["ns"]
    casadi = min(v["ns"] for k, v in fd.items() if k.startswith("CasADi"))
    lines = [
        "mu_dot from (q, mu, mu_ref), eq. 49 (same harness, same states; rel diff to amgen's "
        "forward_dynamics at the 64 states):\n",
        "| implementation | ns/call | / amgen forward_dynamics | rel diff |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {label} | {_fmt(v['ns'])} | {v['ns'] / ours:.2f} | {v['rel']:.1e} |"
        for label, v in fd.items()
    ]
    lines.append(f"\nfastest CasADi / amgen: {casadi / ours:.2f}")
    return "\n".join(lines)


def peer_table(peer, c_times) -> str:
    """The issue's table: amgen next to CasADi, SymForce and wrenfold (ns per call)."""
    if peer is None:
        return (
            "(SymForce / wrenfold not installed: `pip install -e .[bench]` for the joint-space "
            "peers.)"
        )
    t = peer["time"]
    fastest = min(t["casadi"], t["symforce"], t["wrenfold"])
    lines = [
        "Mbar, Cbar q_dot, gbar, J at one state (one C++ executable, g++ -O2, best of the repeats;"
        f" SymForce rel diff {peer['check']['symforce']:.1e}, wrenfold "
        f"{peer['check']['wrenfold']:.1e}):\n",
        "| function | amgen | CasADi C | SymForce C++ | wrenfold C++ | fastest peer / amgen |",
        "|---|---|---|---|---|---|",
        f"| Mbar, Cbar q_dot, gbar, J: `joint_space_terms` | {_fmt(t['amgen'])} "
        f"| {_fmt(t['casadi'])} | {_fmt(t['symforce'])} | {_fmt(t['wrenfold'])} "
        f"| {fastest / t['amgen']:.2f} |",
        f"| the same as four amgen calls | {_fmt(t['amgen4'])} | | | | |",
        f"| their sines and cosines alone (trigonometric floor, {peer['trigonometry']} calls) "
        f"| {_fmt(t['floor'])} | | | | {fastest / t['floor']:.2f} |",
        f"| those and the {peer['stores']} output entries stored, no other arithmetic (output "
        f"floor) | {_fmt(t['stores'])} | | | | {fastest / t['stores']:.2f} |",
        f"| xi, J, M, C mu, g, T mu: `fused_terms` (C harness above) | "
        f"{_fmt(c_times['fused'][0])} | {_fmt(c_times['fused'][1])} | | "
        f"| {c_times['fused'][1] / c_times['fused'][0]:.2f} (CasADi) |",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="paper", help="bundled robot name (default: paper)")
    ap.add_argument("--calls", type=int, default=200_000, help="C calls per timing loop")
    ap.add_argument("--repeats", type=int, default=5, help="timing repeats; the best is kept")
    ap.add_argument("--py-calls", type=int, default=2_000, help="Python calls per timing loop")
    ap.add_argument("--batch", type=int, default=10_000, help="states in the Python batch timing")
    ap.add_argument(
        "--workdir", help="keep the generated sources and harness here (default: a temp dir)"
    )
    ap.add_argument(
        "--no-scaling", action="store_true", help="skip the chain-arm table (scaling.py; minutes)"
    )
    ap.add_argument(
        "--no-generation-time",
        action="store_true",
        help="skip timing the generation of every bundled robot (minutes on a loaded machine)",
    )
    args = ap.parse_args(argv)
    t_start = time.perf_counter()

    with tempfile.TemporaryDirectory(prefix="amgen-bench-") as tmp:
        tmp = Path(args.workdir or tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        model = generate_amgen(args.robot, tmp / "generated")
        cas, t_casadi = generate_casadi(args.robot, tmp / "casadi")
        variants = casadi_forward_dynamics(cas, tmp / "casadi", args.robot)
        harness = write_harness(args.robot, cas, variants, args.calls, args.repeats, tmp)
        cmd, checks, c_times, empty, fd = compile_and_run(
            args.robot, harness, tmp / "generated" / "c", tmp / "casadi", timeout=600
        )
        import peers

        peer = (
            peers.joint_space_table(args.robot, model, cas, tmp, args.calls, args.repeats)
            if peers.available()
            else None
        )
        mod = load_module(tmp / "generated" / "python" / f"am_{args.robot}.py")
        py_times = python_timings(model, mod, args.py_calls, args.repeats)
        batch = batch_timings(mod, model.description.n, args.batch, max(1, args.repeats // 2))
    gen = None if args.no_generation_time else generation_time()

    print(f"## amgen benchmark: robot `{args.robot}`\n")
    compiler = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout
    print(
        f"C: `{cmd}` ({compiler.splitlines()[0]}); "
        f"best of {args.repeats} x {args.calls:,} calls; empty loop {empty:.2f} ns/iter (included)."
    )
    print(f"Python {sys.version.split()[0]}: best of {args.repeats} x {args.py_calls:,} calls.\n")
    print(markdown_table(checks, c_times, py_times))
    print()
    print(fd_table(fd))
    print()
    print(peer_table(peer, c_times))
    worst_py = max(v[2] for v in py_times.values())
    print(f"\nPython check: generated module vs lambdify, max rel diff {worst_py:.1e}.")
    print(
        f"\nPython batches: N = {args.batch:,} random states, per-state calls in a Python loop "
        "against one call with arrays of shape (N, n), the first after the per-state calls and "
        "the next one (best of the repeats):\n"
    )
    print(
        "| function | per-state calls [ns/state] | one batch call [ns/state] | speed-up "
        "| batch call repeated [ns/state] | speed-up, repeated | max abs diff |"
        "\n|---|---|---|---|---|---|---|"
    )
    for name, (single, batched, repeated, diff) in batch.items():
        print(
            f"| {name} | {_fmt(single)} | {_fmt(batched)} | {single / batched:.1f}x "
            f"| {_fmt(repeated)} | {single / repeated:.1f}x | {diff:.1e} |"
        )
    if gen is not None:
        print(
            f"\nGeneration (fresh interpreter, robots {', '.join(gen['robots'])}; {gen['files']} "
            f"files): "
            f"derive + render {gen['generate']:.2f} s, imports {gen['imports']:.2f} s, "
            f"subprocess wall {gen['wall']:.2f} s. (CasADi model build + generate_c for "
            f"`{args.robot}`: {t_casadi:.2f} s.)"
        )
    if not args.no_scaling:
        import scaling

        print("\n" + scaling.scaling_table())
    print(f"\nTotal benchmark run time: {time.perf_counter() - t_start:.1f} s")

    bad = [k for k, (_, rel) in checks.items() if not rel < REL_TOL]
    bad += [k for k, v in fd.items() if not v["rel"] < REL_TOL]
    if peer is not None:
        bad += [k for k, rel in peer["check"].items() if not rel < REL_TOL]
    if bad:
        print(f"\nFAIL: amgen and CasADi differ by >= {REL_TOL} (relative) in: {', '.join(bad)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
