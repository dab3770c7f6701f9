"""``amgen simulate`` / ``experiments`` / ``manipulability`` from the command line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from amgen.control.manipulability import best_configurations, manipulability
from amgen.control.scenario import bundled_scenarios
from amgen.model.description import load_description

CLI = [sys.executable, "-m", "amgen.cli"]


def test_list_prints_every_bundled_scenario():
    result = subprocess.run(
        CLI + ["simulate", "--list"], capture_output=True, text=True, check=True
    )
    names = [line.split()[0] for line in result.stdout.splitlines()]
    assert names == [n for n, _ in bundled_scenarios()]
    assert set(names) == {
        "paper-position-1",
        "paper-position-2",
        "paper-position-3",
        "paper-position-4",
        "paper-trajectory",
        "paper-path",
        "borinot-position",
        "hextilt-position",
    }


def test_simulate_writes_log_and_summary(tmp_path):
    out = tmp_path / "run"
    subprocess.run(
        CLI
        + [
            "simulate",
            "paper-trajectory",
            "--backend",
            "c",
            "--compensation",
            "switch:5",
            "--out",
            str(out),
        ],
        check=True,
        capture_output=True,
    )
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    expected = ["t"] + [
        f"{p}{i}"
        for p, k in (("q", 7), ("mu", 7), ("mu_K", 7), ("mu_ref", 7), ("xi", 4), ("xi_d", 4))
        for i in range(k)
    ]
    assert header == expected
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "rmse_position",
        "rmse_orientation",
        "final_position_error",
        "joint_errors",
        "settings",
        "rmse_position_before_switch",
        "rmse_position_after_switch",
        "saturated_instants",
    ):
        assert key in summary
    assert summary["setting"] == "ideal" and summary["compensation"] == "switch:5"
    rows = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    assert rows.shape == (1501, 37) and rows[1, 0] == pytest.approx(0.1)


@pytest.mark.parametrize(
    "args,phrase",
    [
        (
            ["simulate", "no-such-scenario", "--backend", "c"],
            "not a file and not a bundled scenario",
        ),
        (
            ["simulate", "paper-path", "--backend", "c", "--compensation", "sometimes"],
            "--compensation",
        ),
        (
            ["simulate", "paper-path", "--backend", "c", "--disturbance", "rain"],
            "unknown component 'rain'",
        ),
        (["simulate", "paper-path", "--backend", "c", "--robot", "arm4dof"], "initial.q"),
        (["simulate", "paper-path"], "needs SCENARIO and --backend"),
    ],
)
def test_bad_simulate_arguments_exit_2(args, phrase):
    result = subprocess.run(CLI + args, capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    assert phrase in result.stderr and "Traceback" not in result.stderr


def test_bad_scenario_file_exit_2(tmp_path):
    path = tmp_path / "bad.toml"
    text = (
        (bundled_scenario_path("paper-position-1"))
        .read_text()
        .replace("Gamma = [0.5, 0.5, 0.1, 0.1]", "Gamma = [0.5, 0.5, 0.1]")
    )
    path.write_text(text)
    result = subprocess.run(
        CLI + ["simulate", str(path), "--backend", "python"], capture_output=True, text=True
    )
    assert result.returncode == 2 and f"{path}: kinematic.Gamma" in result.stderr


def bundled_scenario_path(name):
    from amgen.control.scenario import resolve_scenario

    return resolve_scenario(name)


def test_manipulability_helper_finds_a_local_maximum():
    desc = load_description("paper")
    (q, w), *_ = best_configurations(desc, starts=5, seed=1)
    rng = np.random.default_rng(2)
    others = [manipulability(desc, rng.uniform(-np.pi, np.pi, 3)) for _ in range(200)]
    assert w >= max(others) - 1e-9
    for i in range(3):  # stationary: no coordinate direction improves it
        step = np.zeros(3)
        step[i] = 1e-4
        assert (
            manipulability(desc, q + step) <= w + 1e-9
            and manipulability(desc, q - step) <= w + 1e-9
        )
