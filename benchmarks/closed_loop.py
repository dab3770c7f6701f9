"""Cost of the closed loop in C: the whole loop of a scenario (``am_<sid>_simulate``, built for
the host by ``amgen simulate --backend c``) timed around one ctypes call.

Run from the project root::

    python benchmarks/closed_loop.py [--scenario paper-trajectory] [--steps 1000] [--repeats 7]
        [--baseline REV [--rounds 3]]

What is measured (best of ``--repeats``, ideal setting, compensation on, double):

1. ``steps`` control steps with the scenario's plant substeps (RK4 x 10 for the bundled ones):
   the CPU time of the process over the one call (``time.process_time``: on a shared machine
   the wall time also counts the time other jobs hold the cores; it is printed too) and the
   ctypes overhead, about a microsecond, included;
2. the same with 1 substep, so that per control instant ``t(substeps) = c + substeps * w``: the
   control step (reference, kinematic controller, compensation, saturation) plus the loop's own
   bookkeeping (sensor noise added, the log row, the plant's task pose, and the plant's libm
   sines and cosines at the period's start, which its substeps carry on) is ``c``, one RK4 step
   of the plant (four ``forward_dynamics`` and ``coordinate_rates``) is ``w``. The control step
   alone is at most ``c``;
3. one call of 1 step (no plant step): the fixed cost of a call (the Python side's prepare,
   config and arrays, ctypes, one control step), which 1. and 2. spread over their steps; ``c``
   is also printed without it, as a firmware period sees it.

``--baseline REV``: the same measurement for this tree and for the tree of git revision REV,
alternating ``--rounds`` times, each in a fresh process from an overlay that imports amgen, its
templates and its generated code from that tree only (``revisions.overlay``; each tree builds its
loop into its own cache). The CPU figures of every round are printed side by side.

Timings are printed, never asserted; on a shared machine they vary by tens of percent.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def best_seconds(library, scenario, plant, steps: int, repeats: int) -> tuple[float, float]:
    """(best CPU time, best wall time) of one ``am_<sid>_simulate`` call over ``steps``."""
    n = len(scenario.q0)
    zeros = (np.zeros((steps, 3)), np.zeros((steps, n)), np.zeros((steps, n)))
    cpu = wall = float("inf")
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        library.simulate("on", plant, plant, *zeros, steps)
        cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - t0)
    return cpu, wall


def measure(scenario_name: str, steps: int, repeats: int) -> tuple[str, list]:
    """(the table's heading, rows of (label, (CPU s, wall s), scale, unit, goal))."""
    from dataclasses import replace

    from amgen.control.scenario import load_scenario
    from amgen.control.simulate import CLoopLibrary
    from amgen.model.description import load_description
    from amgen.model.parameters import resolve_parameters

    scenario = load_scenario(scenario_name)
    desc = load_description(scenario.robot)
    plant = resolve_parameters(desc, None)
    library = CLoopLibrary(scenario, desc)
    substeps = scenario.substeps
    full = best_seconds(library, scenario, plant, steps, repeats)
    single = replace(scenario, substeps=1)
    one = best_seconds(CLoopLibrary(single, desc), single, plant, steps, repeats)
    fixed = best_seconds(library, scenario, plant, 1, repeats)
    rk4 = [(f - o) / (substeps - 1) / steps for f, o in zip(full, one)]
    control = [o / steps - w for o, w in zip(one, rk4)]
    control_alone = [(o - x) / steps - w for o, x, w in zip(one, fixed, rk4)]
    heading = (
        f"## closed loop in C: scenario `{scenario_name}`, robot `{desc.name}`\n\n"
        f"best of {repeats}; {steps} control steps, RK4 x {substeps} per step\n"
    )
    rows = [
        (f"{steps} control steps, RK4 x {substeps}", full, 1e3, "ms", "<= 5 ms"),
        (f"{steps} control steps, RK4 x 1", one, 1e3, "ms", ""),
        ("one control step + loop bookkeeping (c)", control, 1e9, "ns", "<= 1 us"),
        ("c without the fixed cost of the call", control_alone, 1e9, "ns", "<= 1 us"),
        ("one RK4 step of the plant (w)", rk4, 1e9, "ns", ""),
        ("fixed cost of one call (1 step)", fixed, 1e6, "us", ""),
    ]
    return heading, rows


def compare(args) -> None:
    """This tree against ``args.baseline``, alternating in fresh processes (CPU figures)."""
    from revisions import ROOT, overlay, tree_at  # benchmarks/revisions.py, beside this script

    command = [sys.executable, __file__, "--json", "--scenario", args.scenario]
    command += ["--steps", str(args.steps), "--repeats", str(args.repeats)]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        trees = {"this tree": overlay(ROOT, work / "this")}
        trees[args.baseline] = overlay(tree_at(args.baseline, work / "src"), work / "baseline")
        runs: dict = {name: [] for name in trees}
        for _ in range(args.rounds):
            for name, path in trees.items():
                env = dict(os.environ, PYTHONPATH=str(path))
                out = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
                runs[name].append(json.loads(out.stdout))
    first = runs["this tree"][0]
    print(f"{first['heading']}\nCPU, {args.rounds} rounds alternating\n")
    print(f"| quantity | this tree | {args.baseline} | goal (issue #11) |\n|---|---|---|---|")
    for i, (label, _, scale, unit, goal) in enumerate(first["rows"]):
        cells = [
            " / ".join(f"{run['rows'][i][1][0] * scale:,.3f}" for run in runs[name]) + f" {unit}"
            for name in trees
        ]
        print(f"| {label} | {cells[0]} | {cells[1]} | {goal} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-trajectory")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--baseline", metavar="REV", help="a git revision, measured alternately")
    ap.add_argument("--rounds", type=int, default=3, help="alternations with --baseline")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # a round's output
    args = ap.parse_args(argv)
    if args.baseline:
        compare(args)
        return 0
    heading, rows = measure(args.scenario, args.steps, args.repeats)
    if args.json:
        print(json.dumps({"heading": heading, "rows": rows}))
        return 0
    print(heading)
    print("| quantity | CPU | wall | goal (issue #11) |\n|---|---|---|---|")
    for label, (cpu, wall), scale, unit, goal in rows:
        print(f"| {label} | {cpu * scale:,.3f} {unit} | {wall * scale:,.3f} {unit} | {goal} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
