"""Wall time of ``amgen identify`` with its defaults (delay search by simulation error) on the real
flight, both cross-validation halves, for this source tree and, in the same run, for another one
(the peer: e.g. the previous release, ``git archive <rev> | tar -x -C DIR``).

Run from the project root::

    python benchmarks/identify_speed.py [--baseline-src DIR] [--repeats 3]

Each command runs in a fresh interpreter (``python -m amgen.cli identify ...`` with
``PYTHONPATH`` set to an overlay of the tree, ``revisions.overlay``: the tree alone would take
the generated code, robots and derivation of this checkout's editable install), the trees
alternate within every repeat, and the best of the repeats is printed per tree and half,
together with the identify time the command itself reports (without the interpreter's start-up
and imports) and the delays it found, so that a faster tree can be seen to find the same
delays. The log, ``../shared/data/flight_ident_1.csv``, is not part of the project: without it
the script says so and exits 1. Timings are informative only (on a loaded machine they vary by
tens of percent between runs); nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from revisions import ROOT, overlay

LOG = ROOT.parent / "shared" / "data" / "flight_ident_1.csv"
HALVES = {"first 70 %": ["--fraction", "0.7"], "last 70 %": ["--start", "0.3"]}


def run(tree: Path, half: list, out: Path) -> tuple[float, float, str]:
    """(wall s, the reported identify s, the delay note) of one identify run from ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    command = [sys.executable, "-m", "amgen.cli", "identify", str(LOG)]
    command += ["--robot", "hexacopter-flight", *half, "--out", str(out)]
    clock = time.perf_counter()
    result = subprocess.run(command, env=env, cwd=tree, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - clock
    reported = float(re.search(r"([0-9.]+) s\n", result.stdout).group(1))
    delays = re.search(r"input delay by simulation error \(s\): (.*)", result.stdout).group(1)
    return wall, reported, delays


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-src", type=Path, help="another source tree, timed alongside")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if not LOG.is_file():
        print(f"the real flight log {LOG} is absent (shared/data); nothing timed")
        return 1
    best = {}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": overlay(ROOT, Path(tmp) / "this")}
        if args.baseline_src:
            trees["baseline"] = overlay(args.baseline_src.resolve(), Path(tmp) / "baseline")
        for _ in range(args.repeats):
            for label, tree in trees.items():
                for half, flags in HALVES.items():
                    wall, reported, delays = run(tree, flags, Path(tmp) / "p.toml")
                    key = (label, half)
                    if key not in best or wall < best[key][0]:
                        best[key] = (wall, reported, delays)
    print("| tree | half | wall [s] | identify [s] | delays found |")
    print("|---|---|---|---|---|")
    for (label, half), (wall, reported, delays) in best.items():
        print(f"| {label} | {half} | {wall:.2f} | {reported:.2f} | {delays} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
