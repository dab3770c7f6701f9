"""The benchmark scripts run (issue 11: "a benchmark in the repo that anyone can rerun").

Each script is run once in a configuration of a few seconds (few calls, one repeat, the smallest
robot or chain); the test checks that it exits 0 and prints its table. No timing is asserted:
timings are never a pass/fail criterion. A script whose helpers changed under it (as
``c_timings.py`` once did, calling ``benchmark.write_harness`` with an old signature) fails here.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import benchmark_script

ROOT = Path(__file__).resolve().parents[1]

RUNS = {
    "benchmark.py": (
        [
            "--calls", "100", "--repeats", "1", "--py-calls", "10", "--batch", "50",
            "--no-scaling", "--no-generation-time",
        ],
        "(output floor) |",  # the last table but one: the peers (SymForce, wrenfold) ran
    ),
    "c_timings.py": (["--robot", "paper", "--calls", "10", "--repeats", "1"], "| fused |"),
    "closed_loop.py": (["--steps", "20", "--repeats", "1"], "fixed cost of one call"),
    "compile_parts.py": (
        [
            "--robot", "robots/paper.toml", "--function", "forward_dynamics",
            "--split-ops", "100", "--part-ops", "60", "--calls", "10",
        ],
        "last bit: yes",  # whole and in parts, the same outputs
    ),
    "closed_loop.py, against a revision": (
        ["--baseline", "HEAD", "--rounds", "1", "--steps", "20", "--repeats", "1"],
        "| HEAD |",
    ),
    "fd_revisions.py": (
        ["--against", "HEAD", "--robot", "paper", "--calls", "100", "--repeats", "1"],
        "| paper |",
    ),
    "generate_speed.py": (["--baseline", "HEAD", "--repeats", "1"], "| HEAD |"),
    "generate_speed.py, one robot": (
        ["--baseline", "HEAD", "--repeats", "1", "--robot", "paper"],
        "`amgen generate` of paper,",
    ),
    "python_speed.py": (["--steps", "20", "--repeats", "1", "--batch", "50"], "| fused_terms |"),
    "stages.py": (["paper"], "| derivation |"),
    "stages.py, counting calls": (["--calls", "paper"], "| Python calls [millions] | paper |"),
    "stages.py, two workers": (["--workers", "2", "paper"], "| derivation |"),
    "scaling.py": (["--joints", "2"], "`fused_terms` ops"),
    "snapping.py": (["--robot", "borinot"], "| borinot | fused_terms |"),
}  # fmt: skip


@pytest.mark.parametrize("run", sorted(RUNS))
def test_benchmark_runs(run, tmp_path):
    args, marker = RUNS[run]
    script = run.split(",")[0]
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert marker in done.stdout, done.stdout[-3000:]


def test_trigonometric_floor_is_the_paper_robots_four_angles():
    """The floor beside the peers times the sines and cosines that joint_space_terms needs: for
    the paper robot those of psi, psi + q1 (yaw and the first joint turn about the same z axis,
    so their rotations merge), q2 and q3, each once (q = x, y, z, psi, q1, q2, q3)."""
    from amgen.derive import derive_model

    peers = benchmark_script("peers")
    calls = peers.trigonometric_floor(peers.joint_space_ir(derive_model("paper")))
    angles = {"q[3]", "q[3] + q[4]", "q[5]", "q[6]"}
    assert sorted(calls) == sorted(f"{f}({a})" for f in ("AM_SIN", "AM_COS") for a in angles)


def test_output_floor_stores_the_four_outputs_with_their_zeros():
    """The output floor writes every entry of Mbar (7 x 7), Cbar q_dot, gbar (7) and J (4 x 7)
    of the paper robot, a zero where the physics has one: gravity does no work along x, y, the
    yaw or the first joint (all about or across the vertical), only along z and the two pitch
    joints; the translations x, y, z do not couple with one another in Mbar."""
    from amgen.derive import derive_model

    peers = benchmark_script("peers")
    stores = peers.output_stores(peers.joint_space_ir(derive_model("paper")))
    assert [len(zeros) for zeros in stores] == [49, 7, 7, 28]
    mbar, _, gbar, _ = stores
    assert gbar == [True, True, False, True, True, False, False]
    assert all(mbar[7 * i + j] for i in range(3) for j in range(3) if i != j)
    assert not any(mbar[8 * i] for i in range(7))  # the diagonal


def test_stage_call_counts_repeat():
    """``stages.py --calls`` is the measure that a host's speed does not move: two runs (a fresh
    process each, the same hash seed) count the same calls in every stage to within 1,000. Not
    exactly: SymPy's multiple dispatch orders the types it resolves by their addresses, which
    differ between processes, and two runs of borinot differ by about a hundred calls in 1.9
    million (2026-12-25). Work that depended on a run's shared objects once differed by 10,000
    in one stage, and a count that read the clock would differ by more."""
    script = str(ROOT / "benchmarks" / "stages.py")
    env = dict(os.environ, PYTHONHASHSEED="0")

    def run(*args) -> str:
        command = [sys.executable, script, "--calls", *args, "borinot"]
        return subprocess.run(
            command, capture_output=True, text=True, timeout=600, check=True, env=env
        ).stdout

    first, second = (json.loads(run("--json")) for _ in range(2))
    assert first.keys() == second.keys() and first["total"] > 1  # millions
    for stage in first:
        assert abs(first[stage] - second[stage]) <= 0.001, stage
    assert all(count <= first["total"] for count in first.values())
    table = run()  # what the table prints of such a run
    assert "| Python calls [millions] | borinot |" in table and "| total | " in table


def test_a_stage_run_inside_another_counts_where_the_table_puts_it():
    """``stages.py``'s accounting, on a clock advanced by hand: the regressor's rows formed
    inside the Christoffel symbols' call (as work done while their workers compute would be)
    count in the regressor and the derivation, not in the Christoffel symbols; a stage called
    inside itself counts once, and inside the derivation or not."""
    from collections import defaultdict

    stages = benchmark_script("stages")
    now, own, running = [0.0], defaultdict(float), []

    def wrapped(label, body):
        return stages._timed(own, label, body, lambda: now[0], running)

    def advance(seconds):
        now[0] += seconds

    rows = wrapped("  regressor", lambda: advance(3.0))
    inner = wrapped("  regressor", lambda: advance(1.0))
    christoffel = wrapped("  Christoffel symbols", lambda: (advance(2.0), rows(), advance(0.5)))
    derivation = wrapped("derivation", lambda: (christoffel(), inner(), advance(0.125)))
    outer = wrapped("  regressor", lambda: (advance(0.25), inner()))
    derivation()
    table = stages.rolled_up(own)
    assert table["  Christoffel symbols"] == 2.5
    assert table["  regressor"] == 4.0 and table["derivation"] == 6.625
    outer()  # outside the derivation's call: it counts there all the same
    table = stages.rolled_up(own)
    assert table["  regressor"] == 5.25 and table["derivation"] == 7.875
    assert table["IR"] == 0.0 and not running


def test_scaling_writes_the_cycle_of_axes_it_is_given(tmp_path):
    from amgen.model.description import load_description

    path = tmp_path / "chain3.toml"
    path.write_text(benchmark_script("scaling").chain_description(3, "yx"), encoding="utf-8")
    desc = load_description(path)
    assert [list(j.axis) for j in desc.joints] == [[0, 1, 0], [1, 0, 0], [0, 1, 0]]
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "scaling.py"), "--axes", "yw"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "axes are letters x, y, z" in done.stderr


def test_the_loops_bytecode_count_sees_each_float_operation_of_the_plant(monkeypatch):
    """``python_speed.py``'s exact count of one control step: the plant's RK4 evaluates
    ``_forward_dynamics`` 4 times per substep, and each evaluation executes one ``BINARY_OP`` per
    operation that the function's docstring counts (by the op-count rule, read from the generated
    file here, not from the counter); the same count twice (it is exact)."""
    from amgen.control.scenario import load_scenario
    from amgen.model.description import load_description
    from amgen.runtime import loader

    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # python_speed imports revisions
    speed = benchmark_script("python_speed")
    scenario = load_scenario("paper-trajectory")
    desc = load_description(scenario.robot)
    tree = loader.generated_tree(desc) / "python"
    text = (tree / f"am_{desc.name}.py").read_text()
    form = text[text.index("\ndef _forward_dynamics(") :]
    ops = int(re.search(r"\n    (\d+) operations \(", form).group(1))
    counts = [
        speed.step_bytecodes(speed.load_modules(tree, desc.name), scenario, desc) for _ in range(2)
    ]
    assert counts[0] == counts[1]
    assert counts[0]["_forward_dynamics", "BINARY_OP"] == 4 * scenario.substeps * ops


def test_urdf_arms_counts_the_joints_whose_angle_carries_a_constant(tmp_path, monkeypatch):
    """``urdf_arms.py``'s ``shifted angles`` column (the script itself needs example-robot-data,
    which the tests do not install): a numeric zero_angle, and a numeric rpy angle about the
    joint's own axis, count; a multiple of pi and a fixed rotation across the axis do not."""
    joints = [
        "axis = [1, 0, 0]\nrpy = [-1.8, 0, 0]",  # so100's shoulder: counts
        "axis = [0, 0, 1]\nzero_angle = 0.3",  # counts
        'axis = [0, 0, 1]\nrpy = ["pi/2", 0.0487, "pi"]',  # so101's: across the axis
        'axis = [0, 1, 0]\nrpy = [0, "pi/2", 0]\nzero_angle = "-pi/2"',  # multiples of pi
    ]
    text = "".join(f'[[arm.joint]]\nname = "q{i}"\n{j}\n' for i, j in enumerate(joints))
    path = tmp_path / "arm.toml"
    path.write_text(text)
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # urdf_arms imports scaling
    assert benchmark_script("urdf_arms").shifted_joints(path) == 2
