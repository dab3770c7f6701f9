"""Issue 8: references and control step in generated C, the firmware tree, processor in the loop.

Toolchain: ``arm-none-eabi-gcc`` (with newlib) and ``qemu-system-arm``. Where they are missing the
tests that need them skip with the reason, except in CI (``CI=true``), where a missing tool is a
failure: CI must run them.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import require as _require

from amgen import resources
from amgen.control.firmware import build_firmware, firmware_files, host_library, write_firmware
from amgen.control.pil import compare_logs, run_pil
from amgen.control.refcode import PATH_BOUNDS, scenario_id
from amgen.control.scenario import load_scenario
from amgen.control.simulate import reference_module, simulate
from amgen.model.description import load_description

KINDS = {"position": "paper-position-1", "trajectory": "paper-trajectory", "path": "paper-path"}


def require(*tools):
    """The toolchain (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm):
    a skip with the reason on a developer's machine, a failure in CI (conftest.require)."""
    missing = [t for t in tools if shutil.which(t) is None]
    _require(not missing, ", ".join(missing))


def short_scenario(tmp_path, name: str, duration: float, robot: str | None = None):
    """A bundled scenario with a shorter duration (same file otherwise)."""
    text = (resources.scenarios() / f"{name}.toml").read_text(encoding="utf-8")
    text = re.sub(r"(?m)^duration = .*$", f"duration = {duration}", text)
    if robot:
        text = re.sub(r"(?m)^robot = .*$", f'robot = "{robot}"', text)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def arm4dof_scenario(tmp_path):
    """A position-hold scenario for the 8-coordinate arm4dof (no bundled scenario uses it)."""
    text = """
[scenario]
name = "arm4dof-hold"
robot = "arm4dof"
duration = 1.0
[initial]
q = [1, 2, 3, 0.5, 0.1, -0.4, 0.6, 0.2]
[reference]
kind = "position"
xi_d = [1.5, 2.5, 3.0, 0.7]
[kinematic]
Gamma = [0.5, 0.5, 0.5, 0.5]
sigma = [1, 1, 1, 1]
K2 = [0, 0, 0, 0, 1, 1, 1, 1]
q_d = [0, -0.5, 0.5, 0]
[compensation]
Omega = [0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8]
sigma_mu = [1, 1, 1, 1, 1, 1, 1, 1]
"""
    path = tmp_path / "arm4dof-hold.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


# --------------------------------------------------------------------------------------------
# References: generated C and Python against amgen/references.py (lambdify, an independent path)


def _c_reference(scenario, desc):
    lib = ctypes.CDLL(str(host_library(scenario, desc, "double")))
    fn = getattr(lib, f"am_{scenario_id(scenario)}_reference")
    state = ctypes.create_string_buffer(16)  # {am_real s; int started;}: 16 bytes, zeroed
    ptr = ctypes.POINTER(ctypes.c_double)

    def call(t, xi):
        xi = np.ascontiguousarray(xi, float)
        xi_d, v_d = np.zeros(4), np.zeros(4)
        status = fn(
            state,
            ctypes.c_double(t),
            xi.ctypes.data_as(ptr),
            xi_d.ctypes.data_as(ptr),
            v_d.ctypes.data_as(ptr),
        )
        assert status == 0
        return xi_d, v_d

    return call


def _poses(scenario, desc, count=60):
    """End-effector poses along a closed-loop run (the inputs a reference really sees)."""
    run = simulate(short_scenario_like(scenario, 6.0), desc, "c")
    return run.log[:count, -8:-4], run.log[:count, 0]


def short_scenario_like(scenario, duration):
    from dataclasses import replace

    return replace(scenario, duration=duration)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_generated_references_match_references_py(kind, paper):
    """C (double) and generated Python vs the lambdified reference: 1e-12 (the expressions are
    the same, only CSE and the order of operations differ: a few ulp; the closest point is
    converged to 1e-13 in s)."""
    scenario = load_scenario(KINDS[kind])
    poses, times = _poses(scenario, paper)
    expected = scenario.make_reference()
    c_ref = _c_reference(scenario, paper)
    py = reference_module(scenario, paper)
    state = py.ReferenceState()
    for t, xi in zip(times, poses):
        xi_d, v_d = expected.at(t, xi)
        for got_d, got_v in (c_ref(t, xi), [np.array(v) for v in py.reference(state, t, list(xi))]):
            scale = 1 + np.abs(np.concatenate([xi_d, v_d]))
            assert np.all(np.abs(np.concatenate([got_d - xi_d, got_v - v_d])) <= 1e-12 * scale), (
                kind,
                t,
            )


def test_path_search_bounds_are_documented(paper):
    text = firmware_files(load_scenario("paper-path"), paper, "cortex-m4f")[
        "generated/am_paper_path_reference.h"
    ]
    for key, value in PATH_BOUNDS.items():
        assert str(value) in text, key


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_python_and_whole_loop_c_backends_are_bit_identical(kind, paper, tmp_path):
    scenario = short_scenario(tmp_path, KINDS[kind], 5.0)
    a, b = simulate(scenario, paper, "python"), simulate(scenario, paper, "c")
    assert np.array_equal(a.log, b.log) and np.array_equal(a.true_xi, b.true_xi)
    assert np.array_equal(a.saturated, b.saturated)


def test_float_loop_stays_close_to_double(paper, tmp_path):
    """Single precision: the same trajectory to float accuracy (the loop contracts errors; 1e-3 m
    is ~1e4 float ulps of the 7 m positions, far above what rounding gives and far below the
    tracking error)."""
    scenario = short_scenario(tmp_path, "paper-trajectory", 10.0)
    a, b = simulate(scenario, paper, "c"), simulate(scenario, paper, "c", precision="float")
    assert b.summary["precision"] == "float" and a.summary["precision"] == "double"
    assert np.max(np.abs(a.true_xi - b.true_xi)) < 1e-3
    assert not np.array_equal(a.log, b.log)


def test_simulate_precision_cli(tmp_path):
    from amgen.cli import main

    assert (
        main(
            [
                "simulate",
                "paper-position-1",
                "--backend",
                "python",
                "--precision",
                "float",
                "--out",
                str(tmp_path / "x"),
            ]
        )
        == 2
    )
    assert not (tmp_path / "x").exists()


def test_portable_float_math_accuracy(tmp_path):
    """c_runtime/am_mathf.h against the host libm in double: 3e-7 absolute over [-50, 50]
    (2-3 float ulps of the results' magnitudes: the reduction and the polynomials are each
    correct to about an ulp)."""
    source = tmp_path / "m.c"
    source.write_text("""
#include <math.h>
#include <stdio.h>
#include "am_mathf.h"
int main(void) { double e = 0; int k;
  for (k = 0; k <= 100000; ++k) { float x = -50.0f + 100.0f * (float)k / 100000.0f, y = x / 5.0f;
    double d[5]; int i;
    d[0] = fabs((double)am_sinf(x) - sin((double)x));
    d[1] = fabs((double)am_cosf(x) - cos((double)x));
    d[2] = fabs((double)am_tanhf(y) - tanh((double)y));
    d[3] = fabs((double)am_atan2f(x, 0.7f) - atan2((double)x, 0.7));
    d[4] = fabs((double)am_atan2f(0.3f, x) - atan2(0.3, (double)x));
    for (i = 0; i < 5; ++i) if (d[i] > e) e = d[i]; }
  printf("%.3e\\n", e); return 0; }
""")
    exe = tmp_path / "m"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-ffp-contract=off",
            f"-I{resources.c_runtime()}",
            str(source),
            "-o",
            str(exe),
            "-lm",
        ],
        check=True,
    )
    assert (
        float(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout) < 3e-7
    )


# --------------------------------------------------------------------------------------------
# Cross-compilation


@pytest.mark.parametrize("target", ["cortex-m4f", "cortex-m7"])
@pytest.mark.parametrize("robot_name", ["paper", "hexacopter-flight", "arm4dof"])
def test_every_robot_cross_compiles_warning_free(robot_name, target, tmp_path):
    """The firmware tree (all generated code + runtime + board) with -Wall -Wextra -Wpedantic
    -Wconversion -Wshadow -Wdouble-promotion -Werror (the tree's CMakeLists); float image: no
    soft-double routine linked."""
    require("arm-none-eabi-gcc", "cmake")
    desc = load_description(robot_name)
    scenario = (
        arm4dof_scenario(tmp_path)
        if robot_name == "arm4dof"
        else short_scenario(tmp_path, "paper-trajectory", 1.0, robot=robot_name)
    )
    tree = write_firmware(scenario, desc, target, tmp_path / "fw")
    cmake = (tree / "CMakeLists.txt").read_text()
    for flag in ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Werror"):
        assert flag in cmake
    elf = build_firmware(tree)
    symbols = subprocess.run(
        ["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    if target == "cortex-m4f":
        assert "__aeabi_d" not in symbols


# --------------------------------------------------------------------------------------------
# Processor in the loop


def _pil(tmp_path, kind, target, duration):
    require("arm-none-eabi-gcc", "qemu-system-arm", "cmake")
    desc = load_description("paper")
    scenario = short_scenario(tmp_path, KINDS[kind], duration)
    run, report = run_pil(scenario, desc, target, tmp_path / "pil")
    return scenario, desc, run, report


@pytest.mark.parametrize("kind,duration", [("position", 2.0), ("trajectory", 4.0), ("path", 3.0)])
def test_pil_cortex_m4f_equals_the_float_host_simulation(kind, duration, tmp_path):
    """Same generated C, same options that matter (C99, -O2, -ffp-contract=off), amgen's
    portable float math on both sides: the logs are bit-identical, column by column."""
    scenario, desc, run, report = _pil(tmp_path, kind, "cortex-m4f", duration)
    host = simulate(scenario, desc, "c", precision="float")
    assert np.array_equal(run.log, host.log)
    assert np.array_equal(run.saturated, host.saturated)
    assert (tmp_path / "pil" / "log.csv").read_text() == _csv(host).replace("\r\n", "\n")
    assert json.loads((tmp_path / "pil" / "summary.json").read_text())["precision"] == "float"
    assert report["precision"] == "float" and not report["soft_double_routines"]


def _csv(run):
    import csv
    import io

    out = io.StringIO(newline="")
    writer = csv.writer(out)
    writer.writerow(run.columns)
    writer.writerows([[repr(float(v)) for v in row] for row in run.log])
    return out.getvalue()


def test_pil_cortex_m7_double_matches_within_libm_rounding(tmp_path):
    """Double: newlib's sin/cos/tanh/atan2 and glibc's differ in the last bit for some arguments;
    the loop keeps that at rounding level. Bound of the issue: 1e-6 relative (to each column's
    largest magnitude)."""
    scenario, desc, run, report = _pil(tmp_path, "trajectory", "cortex-m7", 3.0)
    host = simulate(scenario, desc, "c")
    diff = compare_logs(run.log, host.log, run.columns)
    assert max(v["max_rel"] for v in diff.values()) <= 1e-6
    assert report["precision"] == "double"


def test_pil_budgets_paper_trajectory_cortex_m4f(tmp_path):
    """The issue's budgets for the paper robot on the M4F (instruction counts under -icount are
    deterministic, so asserting them is not a timing test)."""
    _, _, _, report = _pil(tmp_path, "trajectory", "cortex-m4f", 2.0)
    ins, stack, size = report["instructions"], report["stack_bytes"], report["size_bytes"]
    for key in ("fused_terms", "kinematic_control", "dynamic_compensation", "control_step"):
        assert ins[key] > 0 and key in stack
    assert max(ins["control_step"], ins["control_step_max_in_run"]) <= 10000
    assert stack["control_step"] <= 2048
    assert size["model_controller_reference_flash"] <= 32 * 1024
    assert report["soft_double_routines"] == []
    assert all(report["budgets"][k] for k in report["budgets"] if k not in ("applies_to", "target"))
    controller_needs = [
        s for s in report["library_symbols_referenced"]["controller"] if not s.startswith("am_")
    ]
    assert set(controller_needs) <= {"sqrtf", "ceilf", "fabsf"}, (
        controller_needs
    )  # portable math: no sinf etc.
    assert math.isclose(ins["control_step"], ins["control_step_mean_in_run"], rel_tol=0.2)


def test_firmware_cli_and_bad_input(tmp_path, capsys):
    from amgen.cli import main

    assert (
        main(
            ["firmware", "paper-position-1", "--target", "cortex-m0", "--out", str(tmp_path / "a")]
        )
        == 2
    )
    assert "amgen: error:" in capsys.readouterr().err and not (tmp_path / "a").exists()
    assert (
        main(
            ["pil", "nonexistent-scenario", "--target", "cortex-m4f", "--out", str(tmp_path / "b")]
        )
        == 2
    )
    assert not (tmp_path / "b").exists()
    assert (
        main(["firmware", "paper-path", "--target", "cortex-m7", "--out", str(tmp_path / "fw")])
        == 0
    )
    readme = (tmp_path / "fw" / "README.md").read_text()
    assert "generated/am_paper_path_reference" in readme and (tmp_path / "fw" / "main.c").is_file()
    assert "control_tick" in (tmp_path / "fw" / "main.c").read_text()


def test_pil_firmware_holds_the_last_safe_command_then_zero_velocity(tmp_path):
    """Issue 10, part 5, in the firmware itself (main.c's control_tick, under QEMU): NaN measured
    velocities make the step fail; the command sent is the last safe one for HOLD_SECONDS, then
    zero velocity, and the loop recovers when the measurements do."""
    from amgen.control.firmware import HOLD_SECONDS

    require("arm-none-eabi-gcc", "qemu-system-arm", "cmake")
    desc = load_description("paper")
    scenario = short_scenario(tmp_path, KINDS["trajectory"], 6.0)
    hold = round(HOLD_SECONDS / scenario.T0)
    short, long = set(range(10, 10 + hold - 2)), set(range(20, 20 + hold + 4))

    def nan_velocity(k, q, mu):
        if k in short | long:
            mu[2] = np.nan

    run, report = run_pil(scenario, desc, "cortex-m4f", tmp_path / "pil", sensor_fault=nan_velocity)
    faults = report["faults"]["instants_and_status"]
    assert [k for k, _ in faults] == sorted(short | long)
    assert {status for _, status in faults} == {1}  # AM_ERR_NONFINITE
    n = desc.n
    mu_ref = run.log[:, [run.columns.index(f"mu_ref{i}") for i in range(n)]]
    for k in sorted(short):
        assert np.array_equal(mu_ref[k], mu_ref[min(short) - 1])
    held, zero = sorted(long)[:hold], sorted(long)[hold:]
    for k in held:
        assert np.array_equal(mu_ref[k], mu_ref[min(long) - 1])
    assert zero and np.all(mu_ref[zero] == 0) and np.any(mu_ref[min(long) - 1] != 0)
    # the same run without faults up to the first one: bit-identical (the float host simulation)
    host = simulate(scenario, desc, "c", precision="float")
    assert np.array_equal(run.log[: min(short)], host.log[: min(short)])
    assert np.all(np.isfinite(run.log)) and len(mu_ref) > max(long) + 1  # recovered, logged
