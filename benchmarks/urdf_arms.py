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

``--check`` also checks each arm as a user would who brings it: ``amgen verify --robot FILE
--states 100`` (its 12 checks: backends against SymPy, the independent CasADi derivation,
physics identities) and the description at its defaults against Pinocchio's model of the same
URDF (``tests/pinocchio_reference.py``, less the links the import dropped; the worst relative
difference of Mbar, Cbar q_dot, gbar and the end-effector at 200 states, within 1e-3 when the
import is right to the snapping tolerance). Pinocchio roots its model at the URDF's root link:
for an arm imported with ``--base`` below it, that comparison is "n/a". The arms after
``xarm7`` in :data:`ARMS` were never used while amgen was written: held out, they show what a
new user's arm meets.

To compare with another revision, run this script with ``PYTHONPATH`` set to an overlay of that
revision's tree (``revisions.overlay``): the ``amgen`` processes it starts inherit it.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import subprocess
import sys
import tempfile
import tomllib
from importlib import metadata
from pathlib import Path

from scaling import amgen_command, stated_ops, timed_generate

# name: (URDF file name in example-robot-data, base link, tip link)
ARMS = {
    "twodofs": ("TwoDofs.urdf", "world", "Tip"),
    "ur5": ("ur5_robot.urdf", "world", "tool0"),
    "so100": ("so100.urdf", "base", "jaw"),
    "so101": ("so101.urdf", "base_link", "moving_jaw_so101_v1_link"),
    "z1": ("z1.urdf", "world", "gripperMover"),
    "kinova": ("kinova.urdf", "base", "j2s6s200_end_effector"),
    "xarm7": ("xarm7.urdf", "world", "link7"),
    # held out (see the module's docstring); the last three with --base below the URDF's root
    "ur3": ("ur3_robot.urdf", "world", "tool0"),
    "ur10": ("ur10_robot.urdf", "world", "tool0"),
    "panda": ("panda.urdf", "panda_link0", "panda_hand_tcp"),
    "talos_arm": ("talos_left_arm.urdf", "arm_left_1_link", "wrist_left_ft_tool_link"),
    "anymal_kinova": ("anymal-kinova.urdf", "base", "j2s6s200_end_effector"),
    "tiago": ("tiago.urdf", "torso_lift_link", "arm_tool_link"),
    "baxter": ("baxter.urdf", "left_arm_mount", "left_hand_link"),
    "b1_z1": ("b1-z1.urdf", "trunk", "gripperMover"),
    # held out, a second set (2026-12-25, later): a finger, a pendulum, legs, a hand's finger,
    # humanoid and mobile manipulators' arms (the last three with --base below the URDF's root)
    "finger_edu": ("finger_edu.urdf", "base_link", "finger_tip_link"),
    "double_pendulum": ("double_pendulum_continuous.urdf", "base_link", "link2"),
    "solo12_leg": ("solo12.urdf", "base_link", "FL_FOOT"),
    "go2_leg": ("go2.urdf", "base", "FL_foot"),
    "allegro_index": ("allegro_right_hand.urdf", "palm_link", "link_3.0_tip"),
    "icub_arm": ("icub_reduced.urdf", "chest", "l_hand_dh_frame"),
    "pr2_arm": ("pr2.urdf", "torso_lift_link", "l_gripper_tool_frame"),
    "g1_arm": ("g1_29dof_rev_1_0.urdf", "torso_link", "left_wrist_yaw_link"),
}
# not in ARMS: tiago_pro.urdf's left arm (torso_lift_link to arm_left_tool_link) writes pi as
# 3.14; imported with the default snapping its derivation passed 12 GB (benchmarks/README.md)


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


def _import(name: str, out: Path) -> tuple[Path, list[str]]:
    """The arm's description written into ``out``, and the links the import dropped."""
    from amgen.model.urdf import import_urdf

    file_name, base, tip = ARMS[name]
    description = out / f"{name}.toml"
    result = import_urdf(urdf_path(file_name), base, tip, name=name)
    description.write_text(result.text)
    return description, result.dropped


def _verify(description: Path, timeout: float) -> str:
    """``amgen verify --states 100`` in a fresh process: "12/12", or the checks that failed."""
    try:
        run = subprocess.run(
            [*amgen_command(), "verify", "--robot", str(description), "--states", "100"],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:  # the arm's row says so; the next arms still run
        return f"timed out after {timeout:.0f} s"
    summary = re.search(r"(\d+) passed, (\d+) failed", run.stdout)
    if summary is None:
        return f"error (exit {run.returncode}): {run.stderr.strip().splitlines()[-1:]}"
    passed, failed = (int(g) for g in summary.groups())
    failing = [line.split("  ")[0] for line in run.stdout.splitlines() if " FAIL " in line]
    return f"{passed}/{passed + failed}" + (f" (failed: {', '.join(failing)})" if failing else "")


def _pinocchio(name: str, description: Path, tree: Path, dropped: list[str]) -> str:
    """The worst relative difference against Pinocchio at the defaults, or why there is none."""
    import yourdfpy

    from amgen.model.description import load_description

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/ of this checkout
    import pinocchio as pin

    from tests import pinocchio_reference as reference

    file_name, base, tip = ARMS[name]
    urdf = urdf_path(file_name)
    robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False).robot
    if base in {j.child for j in robot.joints}:
        return "n/a (base below the URDF's root)"
    desc = load_description(description)
    module_path = tree / "python" / f"am_{name}.py"
    spec = importlib.util.spec_from_file_location(f"am_{name}", module_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    worst = reference.defaults_difference(pin, desc, module, urdf, tip, frozenset(dropped))
    return f"{max(worst.values()):.1e}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", action="append", choices=sorted(ARMS), help="default: all")
    ap.add_argument("--workdir", type=Path, help="keep the descriptions and trees here")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per arm")
    ap.add_argument("--check", action="store_true", help="amgen verify, and against Pinocchio")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.workdir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        checks = " amgen verify | Pinocchio, defaults |" if args.check else ""
        print(
            "| arm | joints | shifted angles | derive + generate [s] | CPU [s] | peak [MB] "
            "| in use [MB] | base parameters | regressor ops | `fused_terms` ops |" + checks
        )
        print("|---|---|---|---|---|---|---|---|---|---|" + "---|---|" * args.check)
        for name in args.arm or list(ARMS):
            description, dropped = _import(name, work)
            joints = len(tomllib.loads(description.read_text())["arm"]["joint"])
            out = work / name
            seconds, cpu, peak, proportional = timed_generate(description, out, args.timeout)
            header = (out / "c" / f"am_{name}.h").read_text()
            theta = int(re.search(rf"#define AM_{name.upper()}_NTHETA (\d+)", header).group(1))
            row = (
                f"| {name} | {joints} | {shifted_joints(description)} | {seconds:.1f} | {cpu:.1f} "
                f"| {peak:.0f} | {proportional:.0f} | {theta} "
                f"| {stated_ops(out, name, 'regressor')} | {stated_ops(out, name)} |"
            )
            if args.check:
                verified = _verify(description, args.timeout)
                row += f" {verified} | {_pinocchio(name, description, out, dropped)} |"
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
