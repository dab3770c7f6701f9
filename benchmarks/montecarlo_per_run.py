"""CPU per Monte-Carlo run: this tree's per-run Python against an earlier commit's, in one process.

    python benchmarks/montecarlo_per_run.py [--against COMMIT] [--compensation LIST] [--repeats R]

A benchmark, not a test (timings vary with the load). The earlier commit's ``simulate.py`` and
``montecarlo.py`` (``git show COMMIT:...``) are imported beside this tree's (the earlier
``montecarlo`` on the earlier ``simulate``'s loop wrapper and sequences; everything else, the
generated code and the built C loop included, is this tree's). Each version computes the rows of
runs 0-11 as a Dask task does (``simulate_runs`` where it exists: the loops of several runs share
the C loop's lanes; else ``simulate_run`` run by run), timed in turn, interleaved R times, so both
see the same load. Prints the median CPU per run of each, split into the C loop calls
(``am_<sid>_simulate`` / ``_simulate_lanes``, timed around each call) and the rest (the Python of
the run), and the largest relative difference between the two versions' rows.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from revisions import file_at  # benchmarks/revisions.py, beside this script

from amgen.control import montecarlo as mc
from amgen.control import simulate as sim


def module_at(commit: str, path: str, name: str, directory: Path):
    file = directory / f"{name}.py"
    file.write_text(file_at(commit, path))
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


C_SECONDS = [0.0]


def timed_function(function):
    """CLoopLibrary.function with the loop's own call timed (CPU) into C_SECONDS."""

    def wrapper(self, name):
        f = function(self, name)
        if not name.endswith(("_simulate", "_simulate_lanes")):
            return f

        def call(*args):
            start = time.process_time()
            try:
                return f(*args)
            finally:
                C_SECONDS[0] += time.process_time() - start

        return call

    return wrapper


RUNS = 12  # per timing: whole groups of lanes (4 runs of 3 variants = 3 calls of 4 loops)


def batch_of(module):
    """The rows of runs 0 .. RUNS-1 as a Dask task of ``module`` computes them."""
    if hasattr(module, "simulate_runs"):  # the loops of several runs share the lanes
        return lambda spec: [row for row, _ in module.simulate_runs(spec, range(RUNS))]
    return lambda spec: [module.simulate_run(spec, r)[0] for r in range(RUNS)]


def cpu_per_run(batch, spec) -> tuple[float, float]:
    """(CPU per run, of which in the C loop calls)."""
    C_SECONDS[0] = 0.0
    start = time.process_time()
    batch(spec)
    return (time.process_time() - start) / RUNS, C_SECONDS[0] / RUNS


def largest_difference(a: list[dict], b: list[dict]) -> tuple[float, str]:
    """The largest relative difference between two versions' rows, and where."""
    worst, where = 0.0, "none"
    for r, (x, y) in enumerate(zip(a, b)):
        for k in x:
            if isinstance(x[k], float) and x[k] != y[k]:
                d = abs(x[k] - y[k]) / max(abs(x[k]), abs(y[k]), 1e-300)
                if d > worst:
                    worst, where = d, f"run {r} {k}"
            elif not isinstance(x[k], float) and x[k] != y[k]:
                return float("inf"), f"run {r} {k}: {x[k]!r} != {y[k]!r}"
    return worst, where


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", default="0160068")
    ap.add_argument("--compensation", default="on,current,off")
    ap.add_argument("--repeats", type=int, default=6)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old_sim = module_at(args.against, "amgen/control/simulate.py", "old_simulate", Path(tmp))
        old_mc = module_at(args.against, "amgen/control/montecarlo.py", "old_montecarlo", Path(tmp))
    old_mc.CLoopLibrary, old_mc._sequences = old_sim.CLoopLibrary, old_sim._sequences
    versions = {args.against: batch_of(old_mc), "this tree": batch_of(mc)}
    spec = mc.make_spec(
        "paper-trajectory", None, None, 1, mc.parse_variants(args.compensation), None
    )
    for library in (old_sim.CLoopLibrary, sim.CLoopLibrary):
        library.function = timed_function(library.function)
    rows = {label: batch(spec) for label, batch in versions.items()}  # builds the loops too
    times = {label: [] for label in versions}
    for _ in range(args.repeats):
        for label, batch in versions.items():
            times[label].append(cpu_per_run(batch, spec))
    a, b = rows.values()
    print(f"compensation {args.compensation}, load average {os.getloadavg()[0]:.1f}")
    for label, t in times.items():
        total, c = (statistics.median(x) * 1000 for x in zip(*t))
        print(
            f"{label}: CPU per run {total:.1f} ms, C loop calls {c:.1f} ms, the rest "
            f"{statistics.median(a - b for a, b in t) * 1000:.1f} ms (medians of {len(t)})"
        )
    worst, where = largest_difference(a, b)
    print(f"rows of runs 0-{RUNS - 1}: largest relative difference {worst:.2g} ({where})")


if __name__ == "__main__":
    main()
