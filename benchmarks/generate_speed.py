"""Wall and CPU time of ``amgen generate`` (every bundled robot, or the ``--robot`` ones; a fresh
process each run) for this tree and, alternating with it in the same run, for the tree of
another git revision.

Run from the project root::

    python benchmarks/generate_speed.py [--baseline REV] [--repeats 10] [--robot FILE ...]

One robot alone is split between two processes (``amgen generate --robot``), several are one
process each.

Each tree runs from an overlay in a temporary directory (``PYTHONPATH`` set to it,
``revisions.overlay``), so that neither tree borrows a module of the other from the editable
install. The baseline is ``git archive REV``; this tree is the working tree as it
is. Every run writes a fresh generated tree, and the two revisions' trees must be equal byte
for byte: if not, they do different work and the script says so and exits 1. Printed per tree:
minimum and median of the wall time, of the CPU time (user + system of the command and its
worker processes, ``os.wait4``) and of the peak memory of its largest process. Timings vary by
tens of percent with the host's load; nothing is asserted.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from revisions import ROOT, overlay, tree_at

COMMAND = "import sys; from amgen.cli import main; sys.exit(main(sys.argv[1:]))"


def run(path: Path, out: Path, robots=()) -> tuple[float, float, float]:
    """(wall s, CPU s, peak MB of the largest process) of one ``amgen generate --out out``
    (of ``robots``, description paths, if any)."""
    env = dict(os.environ, PYTHONPATH=str(path))
    command = [sys.executable, "-c", COMMAND, "generate", "--quiet", "--out", str(out)]
    command += [arg for robot in robots for arg in ("--robot", robot)]
    clock = time.perf_counter()
    process = subprocess.Popen(command, env=env, cwd=path, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - clock
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"amgen generate failed from {path}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def same_files(a: Path, b: Path) -> bool:
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    if files != sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file()):
        return False
    return all(filecmp.cmp(a / f, b / f, shallow=False) for f in files)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="REV", help="a git revision, timed alongside")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument(
        "--robot",
        action="append",
        default=[],
        metavar="FILE",
        help="a bundled name or a description (repeatable)",
    )
    args = parser.parse_args()
    robots = [str(Path(r).resolve()) if Path(r).exists() else r for r in args.robot]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        trees = {"this tree": overlay(ROOT, work / "this")}
        if args.baseline:
            source = tree_at(args.baseline, work / "baseline-src")
            trees[args.baseline] = overlay(source, work / "baseline")
        results: dict = {name: [] for name in trees}
        for k in range(args.repeats):
            for i, (name, path) in enumerate(trees.items()):
                results[name].append(run(path, work / "out" / f"{i}-{k}", robots))
        if args.baseline and not same_files(work / "out" / "0-0", work / "out" / "1-0"):
            print(f"the generated trees of this tree and {args.baseline} differ: not comparable")
            return 1
    which = ", ".join(Path(r).name for r in robots) or "every bundled robot"
    print(f"`amgen generate` of {which}, {args.repeats} runs per tree, alternating\n")
    print("| tree | wall min [s] | wall median [s] | CPU min [s] | CPU median [s] | peak [MB] |")
    print("|---|---|---|---|---|---|")
    for name, rows in results.items():
        wall, cpu, peak = zip(*rows)
        print(
            f"| {name} | {min(wall):.2f} | {statistics.median(wall):.2f} | {min(cpu):.2f} "
            f"| {statistics.median(cpu):.2f} | {max(peak):.0f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
