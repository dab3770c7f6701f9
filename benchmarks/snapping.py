"""Operation counts of the imported robots with and without snapping (``amgen import-urdf``).

Run from the project root::

    python benchmarks/snapping.py [--robot borinot ...] [--workdir DIR]

Each bundled URDF robot is imported twice (default snapping, ``--no-snap``), generated into a
temporary tree (``amgen generate --robot FILE --out DIR``) and the operation counts that the
generated code states per function (state operations after CSE, parameter-only subexpressions
prepared) are printed side by side; a robot whose derivation is refused as too large
(``amgen.limits.MAX_POLYNOMIAL_TERMS``) has none. Counts are deterministic; the seconds are
information only.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

from amgen import resources
from amgen.codegen.emit import generate_tree, write_tree
from amgen.errors import DerivationTooLarge
from amgen.model.description import load_description
from amgen.model.urdf import import_urdf

URDF = {
    "borinot": ("borinot_flying_arm_2.urdf", "borinot__base_link", "flying_arm_2__ee"),
    "hextilt": ("hextilt_flying_arm_5.urdf", "hextilt__base_link", "flying_arm_5__gripper"),
}
FUNCTIONS = (
    "mass_matrix_bar",
    "coriolis_bar_qdot",
    "gravity_bar",
    "task_jacobian",
    "mass_matrix",
    "coriolis_mu",
    "gravity",
    "fused_terms",
)


def op_counts(tree: Path, robot: str) -> dict[str, int]:
    text = (tree / "python" / f"am_{robot}.py").read_text()
    counts = {}
    for block in text.split("\ndef ")[1:]:
        name = block.split("(", 1)[0]
        m = re.search(r"(\d+) operations", block)
        if m:
            counts[name] = int(m.group(1))
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", action="append", choices=sorted(URDF))
    ap.add_argument("--workdir", help="keep the descriptions and trees here")
    args = ap.parse_args()
    if args.workdir:
        rows = measure(args.robot or sorted(URDF), Path(args.workdir))
    else:  # a scratch directory that does not outlive the run
        with tempfile.TemporaryDirectory(prefix="amgen-snapping-") as scratch:
            rows = measure(args.robot or sorted(URDF), Path(scratch))
    print_table(rows)


def measure(robots: list[str], work: Path) -> list[tuple[str, dict]]:
    """Import, generate and count each robot with and without snapping, under ``work``."""
    rows = []
    for robot in robots:
        urdf, base, tip = URDF[robot]
        counts = {}
        for snap in (True, False):
            label = "snapped" if snap else "raw"
            result = import_urdf(
                resources.robots() / "urdf" / urdf, base, tip, name=robot, snap=snap
            )
            path = work / label / f"{robot}.toml"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(result.text)
            start = time.perf_counter()
            try:
                files = generate_tree([load_description(path)])
            except DerivationTooLarge:  # amgen.limits.MAX_POLYNOMIAL_TERMS: no counts
                files = None
            seconds = time.perf_counter() - start
            if files is not None:
                write_tree(files, work / label / f"{robot}-generated")
            counts[label] = (
                op_counts(work / label / f"{robot}-generated", robot) if files else {},
                seconds,
                len(result.snapped),
            )
        rows.append((robot, counts))
    return rows


def print_table(rows: list[tuple[str, dict]]) -> None:
    print("| robot | function | ops snapped | ops without snapping | ratio |")
    print("|---|---|---|---|---|")
    for robot, counts in rows:
        snapped, raw = counts["snapped"][0], counts["raw"][0]
        for f in FUNCTIONS:
            if f in raw:
                ratio = f"{raw[f] / max(snapped[f], 1):.2f}"
                print(f"| {robot} | {f} | {snapped[f]} | {raw[f]} | {ratio} |")
            else:
                print(f"| {robot} | {f} | {snapped[f]} | refused (too large) | |")
        print(
            f"| {robot} | derivation + generation [s] | {counts['snapped'][1]:.0f} | "
            f"{counts['raw'][1]:.0f} | |"
        )
        print(f"| {robot} | values snapped | {counts['snapped'][2]} | 0 | |")


if __name__ == "__main__":
    main()
