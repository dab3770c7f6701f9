"""CPU per Monte-Carlo run: this tree's per-run Python against an earlier commit's, in one process.

    python benchmarks/montecarlo_per_run.py [--against COMMIT] [--compensation LIST] [--repeats R]

A benchmark, not a test (timings vary with the load). The earlier commit's ``simulate.py`` and
``montecarlo.py`` (``git show COMMIT:...``) are imported beside this tree's, and their per-run
Python around the C loop (the disturbance sequences, the decoding of the saturation masks, the
bound check) is patched into ``amgen.control.montecarlo.simulate_run`` in turn, interleaved
R times x 10 runs of paper-trajectory, so both see the same load. Prints the median CPU per run
of each and the row entries that differ.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from amgen.control import montecarlo as mc
from amgen.control import simulate as sim

ROOT = Path(__file__).resolve().parents[1]


def module_at(commit: str, path: str, name: str, directory: Path):
    text = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{commit}:{path}"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    file = directory / f"{name}.py"
    file.write_text(text)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def use(functions) -> None:
    mc._sequences, mc.bound_check, sim.CLoopLibrary.simulate = functions


def cpu_per_run(spec, runs: int = 10) -> float:
    start = time.process_time()
    for r in range(runs):
        mc.simulate_run(spec, r)
    return (time.process_time() - start) / runs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", default="0160068")
    ap.add_argument("--compensation", default="on,current,off")
    ap.add_argument("--repeats", type=int, default=6)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old_sim = module_at(args.against, "amgen/control/simulate.py", "old_simulate", Path(tmp))
        old_mc = module_at(args.against, "amgen/control/montecarlo.py", "old_montecarlo", Path(tmp))
    versions = {
        args.against: (old_sim._sequences, old_mc.bound_check, old_sim.CLoopLibrary.simulate),
        "this tree": (sim._sequences, mc.bound_check, sim.CLoopLibrary.simulate),
    }
    spec = mc.make_spec(
        "paper-trajectory", None, None, 1, mc.parse_variants(args.compensation), None
    )
    mc.simulate_run(spec, 0)  # build and load the loop once
    times = {label: [] for label in versions}
    for _ in range(args.repeats):
        for label, functions in versions.items():
            use(functions)
            times[label].append(cpu_per_run(spec))
    rows = {}
    for label, functions in versions.items():
        use(functions)
        rows[label] = mc.simulate_run(spec, 3)[0]
    a, b = rows.values()
    print(f"compensation {args.compensation}, load average {os.getloadavg()[0]:.1f}")
    for label, t in times.items():
        print(f"{label}: CPU per run {statistics.median(t) * 1000:.1f} ms (median of {len(t)})")
    print("entries of run 3 that differ:", {k: (a[k], b[k]) for k in a if a[k] != b[k]})


if __name__ == "__main__":
    main()
