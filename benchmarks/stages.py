"""Where ``amgen generate`` spends its time for one robot: CPU seconds per stage.

Run from the project root::

    python benchmarks/stages.py [--calls] [--workers N] [ROBOT ...]  # bundled names or
                                                                      # description paths
                                                                      # (default: all)

Each robot is derived and rendered once, in a fresh process, exactly as one worker of ``amgen
generate`` does (``amgen.codegen.emit._derive_and_render``), with the stage functions wrapped
by a timer (``time.process_time``, this process's CPU time, so the waiting on a loaded machine
is not counted; a stage is counted in the stages the table puts it in, wherever it runs, and
in no other: the identifiability report, computed inside the IR's call while its workers
compute, is not counted in the IR):

* derivation (``derive/``, all of ``derive_model``), of which kinematics, the mass matrix Mbar
  (eq. 24), the Christoffel symbols (eq. 32; with the recursive forces and the composite mass
  matrix, formed while its workers compute), gbar (eq. 33), the reference-velocity model (eqs.
  46-50), the regressor (eqs. 51-53; of which the conversion of Mbar and gbar to the
  polynomial ring, and the grouping of the rows' terms into factored columns);
* code generation (``amgen/codegen/``): the IR of all functions (of which the per-function CSE,
  its trigonometry and its second CSE passes), the rendering of the three backends, the
  identifiability report and the paper robot's derivation audit.

The total includes the interpreter's imports of the derivation but not its start. Nothing here
is asserted; quote the numbers with the machine's load.

``--calls`` counts instead the Python function calls each stage makes (``sys.setprofile``'s
``call`` events, in millions; the process runs with ``PYTHONHASHSEED=0``, since the order of
sets and dictionaries changes how often a sort compares): a measure of the interpreted work that
does not depend on the machine's speed or load, for comparing two trees on a host whose speed
varies by tens of percent within the hour. The counting makes each call several times slower.
Two things that would make the count differ between runs are fixed while calls are counted:
SymPy's assumption queries, which try their facts in an order drawn at random
(``sympy.core.random.seed(0)``), and the memory budget's sampler (:mod:`amgen.memory`), whose
calls depend on the wall time (off). Before, four runs of borinot differed by up to 840
calls in 2.1 million, enough to round one stage differently (CI, 2026-12-25).

``--workers N`` (default 1) splits each robot's work between N processes as ``amgen generate
--robot`` does (2): what is measured is then this process's share, the serial work and the
unpickling of the workers' results, which is what the wall time waits for beside the workers.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict

STAGES = (
    ("derive", "derive_model", "derivation"),
    ("derive.model", "kinematics", "  kinematics"),
    ("derive.dynamics", "mass_matrix", "  Mbar"),
    ("derive.dynamics", "christoffel_symbols_and", "  Christoffel symbols"),
    ("derive.dynamics", "gravity_vector", "  gbar"),
    ("derive.model", "reference_velocity_model", "  reference model"),
    ("derive.model", "regressor_and", "  regressor"),
    ("derive.regressor", "_canonical_polynomials", "    of which Mbar, gbar in the ring"),
    ("derive.regressor", "_row_columns", "    of which columns (grouped, factored)"),
    ("codegen.emit", "model_ir_and", "IR"),
    ("codegen.ir", "_function_ir", "  of which functions (CSE)"),
    ("codegen.ir", "reduce_trigonometry", "    of which trigonometry"),
    ("codegen.ir", "_recse", "    of which second CSE passes"),
    ("codegen.emit", "render_robot", "render (3 backends)"),
    ("codegen.emit", "_identifiability_info", "identifiability report"),
    ("codegen.emit", "_identifiability", "identifiability report"),
    ("codegen.audit", "audit_context", "derivation audit (paper)"),
)


_CALLS = [0]  # Python function calls so far, counted by _count


def _count(frame, event, arg) -> None:
    if event == "call":
        _CALLS[0] += 1


def _calls() -> float:
    return _CALLS[0] / 1e6


def _parents() -> dict[str, set]:
    """``{label: the labels of the stages it is part of}``, from the table's indentation."""
    parents, open_ = {}, []  # open_: the enclosing labels of the current one
    for _, _, label in STAGES:
        depth = len(label) - len(label.lstrip())
        open_ = [p for p in open_ if len(p) - len(p.lstrip()) < depth]
        parents.setdefault(label, set()).update(open_)
        open_.append(label)
    return parents


def _timed(own: dict, label: str, f, clock, running: list):
    """``f`` adding to ``own[label]`` its time less that of the stages called inside it
    (``running``: ``[label, time of the stages inside]`` of each stage running, innermost last);
    :func:`rolled_up` then counts each stage in the stages the table puts it in, wherever it ran
    (work done while another stage's workers compute runs inside that stage's call)."""

    @functools.wraps(f)
    def timed(*args, **kwargs):
        t0 = clock()
        running.append([label, 0.0])
        try:
            return f(*args, **kwargs)
        finally:
            _, inside = running.pop()
            spent = clock() - t0
            own[label] += spent - inside
            if running:
                running[-1][1] += spent

    return timed


def rolled_up(own: dict) -> dict:
    """``{label: its own time and that of every stage the table puts in it}``."""
    parents = _parents()
    table = defaultdict(float)
    for label, seconds in own.items():
        for counted in {label} | parents.get(label, set()):
            table[counted] += seconds
    return table


def stage_seconds(robot: str, calls: bool = False, workers: int = 1) -> dict[str, float]:
    """CPU seconds per stage (and ``total``) of one robot's derive + render, in this process
    (``workers`` processes sharing the work); with ``calls``, millions of Python function calls
    instead."""
    import importlib

    from amgen.model.description import load_description

    path = str(load_description(robot).path)
    clock = _calls if calls else time.process_time
    own: dict = defaultdict(float)
    running: list = []
    if calls:
        import sympy.core.random

        # SymPy's assumption queries try their facts in a random order, seeded from the system
        # at import: seeded here, each run takes the same path (the same answers either way)
        sympy.core.random.seed(0)
        # the memory budget's sampler (amgen.memory) runs 4 times a second: its calls depend on
        # the wall time. With SIGALRM taken, there is no budget (and no sampler) to count
        signal.signal(signal.SIGALRM, signal.SIG_IGN)
        sys.setprofile(_count)
    t0 = clock()
    for module, name, label in STAGES:
        mod = importlib.import_module(f"amgen.{module}")
        setattr(mod, name, _timed(own, label, getattr(mod, name), clock, running))
    importlib.import_module("amgen.codegen.emit")._derive_and_render(path, workers)
    table = rolled_up(own)
    table["total"] = clock() - t0
    sys.setprofile(None)
    return dict(table)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="*", help="bundled names or description paths")
    ap.add_argument("--calls", action="store_true", help="Python calls, not CPU seconds")
    ap.add_argument(
        "--workers", type=int, default=1, help="processes per robot; this one's share is measured"
    )
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # one robot, child
    args = ap.parse_args(argv)
    if args.json:
        print(json.dumps(stage_seconds(args.robots[0], args.calls, args.workers)))
        return 0
    from amgen.model.description import bundled_robots

    robots = args.robots or bundled_robots()
    columns = {}
    command = [sys.executable, __file__, "--json", "--workers", str(args.workers)]
    command += ["--calls"] if args.calls else []
    env = dict(os.environ, PYTHONHASHSEED="0") if args.calls else None
    for robot in robots:  # a fresh process each: no SymPy cache carried over
        out = subprocess.run([*command, robot], check=True, capture_output=True, text=True, env=env)
        columns[robot] = json.loads(out.stdout)
    labels = [*dict.fromkeys(label for _, _, label in STAGES), "total"]
    unit = "Python calls [millions]" if args.calls else "CPU [s]"
    print(f"| {unit} | " + " | ".join(columns) + " |")
    print("|" + "---|" * (len(columns) + 1))
    for label in labels:
        cells = " | ".join(f"{columns[r].get(label, 0.0):.2f}" for r in columns)
        print(f"| {label} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
