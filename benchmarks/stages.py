"""Where ``amgen generate`` spends its time for one robot: CPU seconds per stage.

Run from the project root::

    python benchmarks/stages.py [ROBOT ...]   # bundled names or description paths (default: all)

Each robot is derived and rendered once, in a fresh process, exactly as one worker of ``amgen
generate`` does (``amgen.codegen.emit._derive_and_render``), with the stage functions wrapped
by a timer (``time.process_time``, this process's CPU time, so the waiting on a loaded machine
is not counted; nested stages are also counted in their parents):

* derivation (``derive/``, all of ``derive_model``), of which kinematics, the mass matrix Mbar
  (eq. 24), the Christoffel symbols (eq. 32), gbar (eq. 33), the reference-velocity model (eqs.
  46-50), the regressor (eqs. 51-53; of which the conversion of Mbar and gbar to the
  polynomial ring, and the grouping of the rows' terms into factored columns);
* code generation (``amgen/codegen/``): the IR of all functions (of which the per-function CSE,
  its trigonometry and its second CSE passes), the rendering of the three backends, the
  identifiability report and the paper robot's derivation audit.

The total includes the interpreter's imports of the derivation but not its start. Nothing here
is asserted; quote the numbers with the machine's load.
"""

from __future__ import annotations

import argparse
import functools
import json
import subprocess
import sys
import time
from collections import defaultdict

STAGES = (
    ("derive", "derive_model", "derivation"),
    ("derive.model", "kinematics", "  kinematics"),
    ("derive.dynamics", "mass_matrix", "  Mbar"),
    ("derive.dynamics", "christoffel_symbols", "  Christoffel symbols"),
    ("derive.dynamics", "gravity_vector", "  gbar"),
    ("derive.model", "reference_velocity_model", "  reference model"),
    ("derive.model", "regressor", "  regressor"),
    ("derive.regressor", "_canonical_polynomials", "    of which Mbar, gbar in the ring"),
    ("derive.regressor", "_row_columns", "    of which columns (grouped, factored)"),
    ("codegen.emit", "model_ir", "IR"),
    ("codegen.ir", "_function_ir", "  of which functions (CSE)"),
    ("codegen.ir", "reduce_trigonometry", "    of which trigonometry"),
    ("codegen.ir", "_recse", "    of which second CSE passes"),
    ("codegen.emit", "render_robot", "render (3 backends)"),
    ("codegen.emit", "_identifiability", "identifiability report"),
    ("codegen.audit", "audit_context", "derivation audit (paper)"),
)


def _timed(table: dict, label: str, f):
    @functools.wraps(f)
    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return f(*args, **kwargs)
        finally:
            table[label] += time.process_time() - t0

    return timed


def stage_seconds(robot: str) -> dict[str, float]:
    """CPU seconds per stage (and ``total``) of one robot's derive + render, in this process."""
    import importlib

    from amgen.model.description import load_description

    path = str(load_description(robot).path)
    table: dict = defaultdict(float)
    t0 = time.process_time()
    for module, name, label in STAGES:
        mod = importlib.import_module(f"amgen.{module}")
        setattr(mod, name, _timed(table, label, getattr(mod, name)))
    importlib.import_module("amgen.codegen.emit")._derive_and_render(path)
    table["total"] = time.process_time() - t0
    return dict(table)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="*", help="bundled names or description paths")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # one robot, child
    args = ap.parse_args(argv)
    if args.json:
        print(json.dumps(stage_seconds(args.robots[0])))
        return 0
    from amgen.model.description import bundled_robots

    robots = args.robots or bundled_robots()
    columns = {}
    for robot in robots:  # a fresh process each: no SymPy cache carried over
        out = subprocess.run(
            [sys.executable, __file__, "--json", robot], check=True, capture_output=True, text=True
        )
        columns[robot] = json.loads(out.stdout)
    labels = [label for _, _, label in STAGES] + ["total"]
    print("| CPU [s] | " + " | ".join(columns) + " |")
    print("|" + "---|" * (len(columns) + 1))
    for label in labels:
        cells = " | ".join(f"{columns[r].get(label, 0.0):.2f}" for r in columns)
        print(f"| {label} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
