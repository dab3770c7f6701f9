"""Real arms from URDF: example-robot-data's arms imported and generated, each in a fresh process.

Run from the project root (needs ``pip install example-robot-data``: 131 MB of meshes, so not a
dependency of amgen or of its tests)::

    python benchmarks/urdf_arms.py [--arm so100 ...] [--workdir DIR] [--timeout S]

Each arm of :data:`ARMS` is imported from its URDF with the default snapping (``amgen import-urdf
URDF --base LINK --tip LINK``; the link that carries the arm becomes the platform) into a
temporary directory (``--workdir`` keeps the descriptions and trees), and ``amgen generate
--robot FILE --out DIR`` runs on it (:func:`scaling.timed_generate`: wall and CPU seconds, peak
memory, resident and in use). Printed per arm: its joints, how many of them carry a constant
angle that is not a multiple of pi (a ``zero_angle`` or an ``rpy`` rotation about the joint's
own axis, which the regressor takes as a shifted angle), the times, the memory, the base
parameters (``AM_<ROBOT>_NTHETA``) and the op counts the generated C states for the regressor
and ``fused_terms``. Timings are of this machine at the time of the run; nothing here is
asserted.

To compare with another revision, run this script with ``PYTHONPATH`` set to an overlay of that
revision's tree (``revisions.overlay``): the ``amgen`` processes it starts inherit it.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import tomllib
from importlib import metadata
from pathlib import Path

from scaling import stated_ops, timed_generate

# name: (URDF file name in example-robot-data, base link, tip link)
ARMS = {
    "twodofs": ("TwoDofs.urdf", "world", "Tip"),
    "ur5": ("ur5_robot.urdf", "world", "tool0"),
    "so100": ("so100.urdf", "base", "jaw"),
    "so101": ("so101.urdf", "base_link", "moving_jaw_so101_v1_link"),
    "z1": ("z1.urdf", "world", "gripperMover"),
    "kinova": ("kinova.urdf", "base", "j2s6s200_end_effector"),
    "xarm7": ("xarm7.urdf", "world", "link7"),
}


def urdf_path(file_name: str) -> Path:
    """The URDF in example-robot-data's installed share directory; exit 1 if not installed."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        sys.exit("urdf_arms.py needs example-robot-data: pip install example-robot-data")
    robots = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    found = sorted(robots.rglob(file_name))
    if not found:
        sys.exit(f"{file_name}: not in example-robot-data {dist.version} ({robots})")
    return found[0]


def shifted_joints(description: Path) -> int:
    """Joints with a zero_angle, or an rpy rotation about their own axis, that is a number of rad
    other than 0 (an angle written as a multiple of pi is a string in the description)."""
    joints = tomllib.loads(description.read_text())["arm"]["joint"]
    count = 0
    for joint in joints:
        axis = [abs(a) for a in joint.get("axis", [])]
        rpy = joint.get("rpy", [0, 0, 0])
        about_axis = [rpy[i] for i in range(3) if axis == [float(i == k) for k in range(3)]]
        numbers = [joint.get("zero_angle", 0), *about_axis]
        count += any(isinstance(v, (int, float)) and v != 0 for v in numbers)
    return count


def _import(name: str, out: Path) -> Path:
    from amgen.model.urdf import import_urdf

    file_name, base, tip = ARMS[name]
    description = out / f"{name}.toml"
    description.write_text(import_urdf(urdf_path(file_name), base, tip, name=name).text)
    return description


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", action="append", choices=sorted(ARMS), help="default: all")
    ap.add_argument("--workdir", type=Path, help="keep the descriptions and trees here")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per arm")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        print(
            "| arm | joints | shifted angles | derive + generate [s] | CPU [s] | peak [MB] "
            "| in use [MB] | base parameters | regressor ops | `fused_terms` ops |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name in args.arm or list(ARMS):
            description = _import(name, work)
            joints = len(tomllib.loads(description.read_text())["arm"]["joint"])
            out = work / name
            seconds, cpu, peak, proportional = timed_generate(description, out, args.timeout)
            header = (out / "c" / f"am_{name}.h").read_text()
            theta = int(re.search(rf"#define AM_{name.upper()}_NTHETA (\d+)", header).group(1))
            print(
                f"| {name} | {joints} | {shifted_joints(description)} | {seconds:.1f} | {cpu:.1f} "
                f"| {peak:.0f} | {proportional:.0f} | {theta} "
                f"| {stated_ops(out, name, 'regressor')} | {stated_ops(out, name)} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
