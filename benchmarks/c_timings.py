"""Generated C timings of several robots side by side (the C part of ``benchmark.py`` only).

Run from the project root::

    python benchmarks/c_timings.py [--robot paper --robot borinot ...] [--calls N] [--repeats R]

For each robot, the committed generated C (no re-derivation) and what ``benchmark.py`` does for
C (the same harness, ``gcc -O2``, best of
``--repeats`` loops of ``--calls`` calls, amgen with prepared parameters vs CasADi's C), without
the Python and generation-time parts. Prints one markdown table: ns per call for each function,
amgen / CasADi per robot, and the operation counts the generated code states.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from benchmark import (  # noqa: E402
    BENCHES,
    casadi_forward_dynamics,
    compile_and_run,
    generate_casadi,
    write_harness,
)
from snapping import op_counts  # noqa: E402

from amgen import resources  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", action="append")
    ap.add_argument("--calls", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    robots = args.robot or ["paper", "borinot", "hextilt"]
    results = {}
    with tempfile.TemporaryDirectory(prefix="amgen-ctime-") as tmp:
        for robot in robots:
            work = Path(tmp) / robot
            # the committed tree: exactly what `amgen generate` writes (test_generated.py)
            shutil.copytree(resources.generated(), work / "generated")
            shutil.copy(resources.c_runtime() / "am_common.h", work / "generated" / "c")
            cas, _ = generate_casadi(robot, work / "casadi")
            variants = casadi_forward_dynamics(cas, work / "casadi", robot)
            harness = write_harness(robot, cas, variants, args.calls, args.repeats, work)
            _, checks, times, empty, _ = compile_and_run(
                robot, harness, work / "generated" / "c", work / "casadi", timeout=900
            )
            results[robot] = (times, checks, op_counts(work / "generated", robot), empty)
    head = (
        "| function | "
        + " | ".join(f"{r} ops | {r} amgen C [ns] | {r} CasADi C [ns]" for r in robots)
        + " |"
    )
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for b in BENCHES:
        cells = []
        for r in robots:
            times, _, ops, _ = results[r]
            a, c = times[b.label]
            cells.append(f"{ops.get(b.amgen, '-')} | {a:.1f} | {c:.1f}")
        print(f"| {b.label} | " + " | ".join(cells) + " |")
    worst = max(rel for r in robots for _, rel in results[r][1].values())
    print(
        f"\namgen vs CasADi C, max relative difference: {worst:.1e}; empty loop "
        + ", ".join(f"{r} {results[r][3]:.1f} ns" for r in robots)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
