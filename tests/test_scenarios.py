"""Scenarios: the six bundled ones hold the paper's tables; invalid files stop with one clear
message."""

import dataclasses
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from amgen import resources
from amgen.control.references import PathReference, PositionReference, TrajectoryReference
from amgen.control.scenario import Scenario, bundled_scenarios, default_limits, load_scenario
from amgen.errors import AmgenInputError

PI = math.pi
NAMES = [
    "paper-path",
    "paper-position-1",
    "paper-position-2",
    "paper-position-3",
    "paper-position-4",
    "paper-trajectory",
]
TEXT = {name: (resources.scenarios() / f"{name}.toml").read_text() for name in NAMES}
OMEGA = (0.85, 0.85, 0.8, 0.64, 0.8, 0.8, 0.8)  # Table 5 (and 6)
LOWER = (-18, -18, -3, -2.618, -4.71, -4.71, -4.71)
UPPER = (18, 18, 5, 2.618, 4.71, 4.71, 4.71)


def test_exactly_the_six_bundled_scenarios():
    """The paper's six, and one for each robot imported from a URDF."""
    listed = bundled_scenarios()
    assert [name for name, _ in listed] == ["borinot-position", "hextilt-position"] + NAMES
    assert all(summary for _, summary in listed)


@pytest.mark.parametrize("name", NAMES)
def test_bundled_scenario_loads(name):
    sc = load_scenario(name)
    assert isinstance(sc, Scenario)
    assert sc.name == name and sc.path == resources.scenarios() / f"{name}.toml"
    assert sc.robot == "paper" and sc.T0 == 0.1 and sc.substeps == 10 and sc.n == 7
    assert sc.mu0 == (0.0,) * 7 and sc.damping == 0.0
    assert sc.sigma == (1.0,) * 4 and sc.sigma_mu == (1.0,) * 7
    assert sc.Omega == OMEGA
    assert sc.lower == LOWER and sc.upper == UPPER
    assert load_scenario(resources.scenarios() / f"{name}.toml") == sc  # by path too
    ref = sc.make_reference()
    xi = np.array([1.0, 2.0, 3.0, 0.0])
    xi_d, v_d = ref.at(0.0, xi)
    assert (
        xi_d.shape == (4,)
        and v_d.shape == (4,)
        and np.all(np.isfinite(xi_d))
        and np.all(np.isfinite(v_d))
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.T0 = 0.2
    assert "#" in TEXT[name].splitlines()[0] and "Table" in TEXT[name].splitlines()[0]


Q0_TABLE_4 = {
    1: (12, 9, 14, 0, PI / 4, 0, PI / 3),
    2: (-10, 8, 9, PI / 4, -PI / 4, 0, PI / 3),
    3: (-10, 12, 5, -PI / 6, -PI / 4, 0, PI / 3),
    4: (14, -7, 3, PI / 3, -PI / 4, 0, PI / 3),
}


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_table_4(k):
    sc = load_scenario(f"paper-position-{k}")
    np.testing.assert_allclose(sc.q0, Q0_TABLE_4[k], rtol=0, atol=1e-15)
    assert sc.reference["kind"] == "position"
    ref = sc.make_reference()
    assert isinstance(ref, PositionReference)
    xi_d, v_d = ref.at(17.0, np.zeros(4))
    np.testing.assert_array_equal(xi_d, [2, 3, 2, 0.5])
    np.testing.assert_array_equal(v_d, np.zeros(4))
    assert sc.Gamma == (0.5, 0.5, 0.1, 0.1)
    assert sc.K2 == (0, 0, 0, 0, 1.5, 1.75, 1.75)
    np.testing.assert_allclose(sc.q_d, (0, -PI / 3, 3 * PI / 4))
    # long enough for the saturated z channel: (ln(|e0|/0.01) + |e0|) / Gamma_z with |e0| <= 11.5 m
    assert sc.duration >= (math.log(11.475 / 0.01) + 11.475) / 0.1


def test_table_5():
    sc = load_scenario("paper-trajectory")
    np.testing.assert_allclose(sc.q0, (4, 2, 9, PI / 3, -PI / 6, 0, 3 * PI / 4))
    assert sc.Gamma == (0.8, 0.8, 1.5, 2.0)
    assert sc.K2 == (0, 0, 0, 0, 1.5, 1.75, 2.75)
    np.testing.assert_allclose(sc.q_d, (0, -PI / 3, 3 * PI / 2))
    assert sc.duration == 150.0
    ref = sc.make_reference()
    assert isinstance(ref, TrajectoryReference)
    t = 10.0
    xi_d, v_d = ref.at(t, np.zeros(4))
    dx, dy = 4 * 0.35 * math.cos(0.35 * t), 8 * 0.175 * math.cos(0.175 * t)
    np.testing.assert_allclose(
        xi_d,
        [
            4 * math.sin(0.35 * t) + 2,
            8 * math.sin(0.175 * t) - 1,
            0.5 * math.sin(0.525 * t) + 7,
            math.atan2(dy, dx),
        ],
    )
    np.testing.assert_allclose(v_d[:3], [dx, dy, 0.5 * 0.525 * math.cos(0.525 * t)])


def test_table_6():
    sc = load_scenario("paper-path")
    np.testing.assert_allclose(sc.q0, (3, 2, 8, PI / 3, -PI / 9, 0, PI / 2))
    assert sc.Gamma == (1.0, 1.0, 1.5, 1.8)
    assert sc.K2 == (0, 0, 0, 0, 1.5, 2, 4)
    np.testing.assert_allclose(sc.q_d, (0, -PI / 3, 3 * PI / 2))
    ref = sc.make_reference()
    assert isinstance(ref, PathReference)
    assert ref.speed == 1.5 and ref.scan == pytest.approx((0, PI / 6))
    s = 0.05
    p = np.array([8 * math.sin(12 * s) + 3, 6 * math.cos(12 * s) + 12, 0.5 * math.cos(60 * s) + 10])
    ref.reset(s + 0.003)
    xi_d, v_d = ref.at(0.0, np.array([*p, 0.0]))
    dp = np.array([96 * math.cos(12 * s), -72 * math.sin(12 * s), -30 * math.sin(60 * s)])
    np.testing.assert_allclose(xi_d, [*p, math.atan2(dp[1], dp[0])], atol=1e-9)
    np.testing.assert_allclose(v_d[:3], 1.5 * dp / np.linalg.norm(dp), atol=1e-12)
    # one lap (about 45.6 m at 1.5 m/s) and the approach fit in the duration
    assert sc.duration >= 45.6 / 1.5 + 15


def test_default_limits_for_other_arms():
    lower, upper = default_limits(9)
    assert lower == (-18, -18, -3, -2.618) + (-4.71,) * 5
    assert upper == (18, 18, 5, 2.618) + (4.71,) * 5
    assert default_limits() == (LOWER, UPPER)


# --------------------------------------------------------------------------------------------
# Invalid files

BASE = TEXT["paper-position-1"]
TRAJECTORY = TEXT["paper-trajectory"]
PATH = TEXT["paper-path"]

# (base text, what to replace, with what, the key the message must name, a phrase it must contain)
BROKEN = [
    (BASE, 'robot = "paper"', 'robot = "paper"\ncolour = "red"', "scenario.colour", "unknown key"),
    (BASE, "[compensation]", "[extra]\na = 1\n\n[compensation]", "extra", "unknown key"),
    (
        BASE,
        "[kinematic]\nGamma = [0.5, 0.5, 0.1, 0.1]",
        "[kinematic]\ngain = 1\nGamma = [0.5, 0.5, 0.1, 0.1]",
        "kinematic.gain",
        "unknown key",
    ),
    (BASE, "duration = 300.0", "", "scenario.duration", "missing required key"),
    (
        BASE,
        "Gamma = [0.5, 0.5, 0.1, 0.1]",
        "Gamma = [0.5, 0.5, 0.1]",
        "kinematic.Gamma",
        "must have 4 entries",
    ),
    (
        BASE,
        "K2 = [0, 0, 0, 0, 1.5, 1.75, 1.75]",
        "K2 = [0, 0, 0, 1.5, 1.75, 1.75]",
        "kinematic.K2",
        "must have 7 entries",
    ),
    (
        BASE,
        'q_d = [0, "-pi/3", "3*pi/4"]',
        'q_d = [0, "-pi/3"]',
        "kinematic.q_d",
        "must have 3 entries",
    ),
    (
        BASE,
        'q = [12, 9, 14, 0, "pi/4", 0, "pi/3"]',
        'q = [12, 9, 14, 0, "pi/4", 0]',
        "initial.q",
        "must have 7 entries",
    ),
    (BASE, "mu = [0, 0, 0, 0, 0, 0, 0]", "mu = [0, 0, 0]", "initial.mu", "must have 7 entries"),
    (
        BASE,
        "sigma_mu = [1, 1, 1, 1, 1, 1, 1]",
        "sigma_mu = 1",
        "compensation.sigma_mu",
        "must be a list",
    ),
    (BASE, "duration = 300.0", "duration = inf", "scenario.duration", "must be finite"),
    (
        BASE,
        "Gamma = [0.5, 0.5, 0.1, 0.1]",
        "Gamma = [nan, 0.5, 0.1, 0.1]",
        "kinematic.Gamma[0]",
        "must be finite",
    ),
    (BASE, "xi_d = [2, 3, 2, 0.5]", "xi_d = [2, 3, 2, inf]", "reference.xi_d[3]", "must be finite"),
    (
        BASE,
        'q = [12, 9, 14, 0, "pi/4", 0, "pi/3"]',
        'q = [12, 9, 14, 0, "pi/4", 0, "3pi/2 / 2"]',
        "initial.q[6]",
        "is not an angle",
    ),
    (
        BASE,
        'q = [12, 9, 14, 0, "pi/4", 0, "pi/3"]',
        'q = [12, 9, 14, 0, "pi/0", 0, "pi/3"]',
        "initial.q[4]",
        "division by zero",
    ),
    (
        BASE,
        'q = [12, 9, 14, 0, "pi/4", 0, "pi/3"]',
        'q = ["pi", 9, 14, 0, "pi/4", 0, "pi/3"]',
        "initial.q[0]",
        "must be a number",
    ),
    (
        BASE,
        'q_d = [0, "-pi/3", "3*pi/4"]',
        'q_d = [0, "-pi/3", "__import__(\'os\')"]',
        "kinematic.q_d[2]",
        "is not an angle",
    ),
    (BASE, 'kind = "position"', 'kind = "circle"', "reference.kind", "unknown kind 'circle'"),
    (BASE, 'kind = "position"', 'kind = "position"\nspeed = 1.5', "reference.speed", "unknown key"),
    (BASE, "xi_d = [2, 3, 2, 0.5]", "xi_d = [2, 3, 2]", "reference.xi_d", "list of 4 entries"),
    (
        TRAJECTORY,
        '"8*sin(0.175*t) - 1"',
        "\"__import__('os').system('ls')\"",
        "reference.xi_d[1]",
        "not allowed",
    ),
    (
        TRAJECTORY,
        '"8*sin(0.175*t) - 1"',
        '"8*sin(0.175*s) - 1"',
        "reference.xi_d[1]",
        "unknown name 's'",
    ),
    (
        TRAJECTORY,
        '"atan2(dy, dx)",',
        '"atan2(dy, dx"',
        "reference.xi_d[3]",
        "not a valid expression",
    ),
    (
        PATH,
        'orientation = "atan2(dy, dx)"',
        'orientation = "dy.real"',
        "reference.orientation",
        "attribute access",
    ),
    (PATH, "speed = 1.5", "speed = -1.5", "reference.speed", "must be > 0"),
    (
        PATH,
        'p = ["8*sin(12*s) + 3", "6*cos(12*s) + 12", "0.5*cos(60*s) + 10"]',
        'p = ["8*sin(12*s) + 3"]',
        "reference.p",
        "list of 3 entries",
    ),
    (BASE, "\nT0 = 0.1\n", "\nT0 = 0\n", "scenario.T0", "must be > 0"),
    (BASE, "substeps = 10", "substeps = 2.5", "scenario.substeps", "must be an integer"),
    (BASE, "substeps = 10", "substeps = 0", "scenario.substeps", "must be >= 1"),
    (BASE, "duration = 300.0", "duration = -1", "scenario.duration", "must be > 0"),
    (BASE, "sigma = [1, 1, 1, 1]", "sigma = [1, 0, 1, 1]", "kinematic.sigma[1]", "must be > 0"),
    (
        BASE,
        "Gamma = [0.5, 0.5, 0.1, 0.1]",
        "Gamma = [0.5, -0.5, 0.1, 0.1]",
        "kinematic.Gamma[1]",
        "must be > 0",
    ),
    (
        BASE,
        "Gamma = [0.5, 0.5, 0.1, 0.1]",
        "Gamma = [0.5, 0.5, 10, 0.1]",
        "kinematic.Gamma[2]",
        "must be < 1",
    ),
    (
        BASE,
        "K2 = [0, 0, 0, 0, 1.5, 1.75, 1.75]",
        "K2 = [0, 0, 0, 0, -1.5, 1.75, 1.75]",
        "kinematic.K2[4]",
        "must be >= 0",
    ),
    (BASE, "damping = 0.0", "damping = -0.1", "kinematic.damping", "must be >= 0"),
    (BASE, "Omega = [0.85,", "Omega = [1.0,", "compensation.Omega[0]", "must be in [0, 1)"),
    (
        BASE,
        "sigma_mu = [1, 1, 1, 1, 1, 1, 1]",
        "sigma_mu = [1, 1, 1, 1, 1, 1, 0]",
        "compensation.sigma_mu[6]",
        "must be > 0",
    ),
    (
        BASE,
        "sigma_mu = [1, 1, 1, 1, 1, 1, 1]",
        "sigma_mu = [1, 1, 1, 1, 1, 1, 1]\n\n[limits]\nlower = [-1, -1, -1, -1, -1, 2, "
        "-1]\nupper = [1, 1, 1, 1, 1, 1, 1]",
        "limits.lower[5]",
        "must be < limits.upper[5]",
    ),
    (
        BASE,
        "sigma_mu = [1, 1, 1, 1, 1, 1, 1]",
        "sigma_mu = [1, 1, 1, 1, 1, 1, 1]\n\n[limits]\nlower = [-1, -1, -1, -1, -1, -1, -1]",
        "limits.upper",
        "missing required key",
    ),
    (
        BASE,
        'robot = "paper"',
        'robot = "no-such-robot"',
        "scenario.robot",
        "neither a bundled robot",
    ),
    (BASE, 'robot = "paper"', "robot = 7", "scenario.robot", "must be a string"),
    (BASE, 'name = "paper-position-1"', 'name = ""', "scenario.name", "must not be empty"),
    (
        BASE,
        "[compensation]\nOmega",
        "[compensations]\nOmega",
        "compensation",
        "missing required key",
    ),
]


def _write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("base,old,new,key,phrase", BROKEN, ids=[f"{b[3]}:{b[4]}" for b in BROKEN])
def test_invalid_scenario_names_file_and_key(tmp_path, base, old, new, key, phrase):
    assert old in base
    path = _write(tmp_path, base.replace(old, new, 1))
    with pytest.raises(AmgenInputError) as err:
        load_scenario(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert phrase in message, message
    assert "\n" not in message


def test_not_toml(tmp_path):
    path = _write(tmp_path, "[scenario\nname = 1")
    with pytest.raises(AmgenInputError, match=re.escape(f"{path}: not valid TOML")):
        load_scenario(path)


def test_unknown_bundled_name_and_missing_file(tmp_path):
    with pytest.raises(AmgenInputError, match="not a file and not a bundled scenario .*paper-path"):
        load_scenario("no-such-scenario")
    with pytest.raises(AmgenInputError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")


def test_defaults_when_optional_keys_are_left_out(tmp_path):
    text = BASE
    for line in [
        '\nrobot = "paper"\n',
        "\nT0 = 0.1\n",
        "\nsubsteps = 10\n",
        "\nmu = [0, 0, 0, 0, 0, 0, 0]  # at rest (hovering)\n",
        "\ndamping = 0.0  # the exact right pseudo-inverse of eq. 60\n",
    ]:
        assert line in text
        text = text.replace(line, "\n", 1)
    text = text.replace('\nsummary = "', '\n# summary = "', 1)
    sc = load_scenario(_write(tmp_path, text))
    assert (sc.robot, sc.T0, sc.substeps, sc.damping, sc.summary) == ("paper", 0.1, 10, 0.0, "")
    assert sc.mu0 == (0.0,) * 7 and (sc.lower, sc.upper) == (LOWER, UPPER)


def test_angles_numbers_and_limits(tmp_path):
    text = BASE.replace(
        'q = [12, 9, 14, 0, "pi/4", 0, "pi/3"]',
        'q = [12, 9, 14.5, "-pi/6", "0.5*pi", " + 2 pi / 3 ", 0.25]',
    )
    text = text.replace('q_d = [0, "-pi/3", "3*pi/4"]', 'q_d = ["pi", "-3*pi/4", "1e-1*pi"]')
    text += "\n[limits]\nlower = [-1, -2, -3, -4, -5, -6, -7]\nupper = [1, 2, 3, 4, 5, 6, 7.5]\n"
    sc = load_scenario(_write(tmp_path, text))
    np.testing.assert_allclose(sc.q0, (12, 9, 14.5, -PI / 6, PI / 2, 2 * PI / 3, 0.25))
    np.testing.assert_allclose(sc.q_d, (PI, -3 * PI / 4, 0.1 * PI))
    assert sc.lower == (-1, -2, -3, -4, -5, -6, -7) and sc.upper == (1, 2, 3, 4, 5, 6, 7.5)


def test_robot_file_relative_to_the_scenario(tmp_path):
    (tmp_path / "robots").mkdir()
    robot = tmp_path / "robots" / "mine.toml"
    robot.write_text(
        (resources.robots() / "paper.toml").read_text().replace('name = "paper"', 'name = "mine"')
    )
    sc = load_scenario(
        _write(tmp_path, BASE.replace('robot = "paper"', 'robot = "robots/mine.toml"'))
    )
    assert sc.robot == str(robot.resolve())


def test_a_robot_given_with_the_scenario_replaces_the_one_it_names(tmp_path):
    """``--robot FILE`` with a scenario whose robot file is elsewhere (shared without it): the
    scenario's name is not resolved, only checked to be a string; without a robot it must
    resolve. The CLI runs it on the robot given."""
    path = _write(tmp_path, BASE.replace('robot = "paper"', 'robot = "robots/elsewhere.toml"'))
    with pytest.raises(AmgenInputError, match="scenario.robot: 'robots/elsewhere.toml' is neither"):
        load_scenario(path)
    assert load_scenario(path, 7).robot == "robots/elsewhere.toml"
    with pytest.raises(AmgenInputError, match="scenario.robot: must be a string"):
        load_scenario(_write(tmp_path, BASE.replace('robot = "paper"', "robot = 7"), "7.toml"), 7)
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "amgen.cli",
            "simulate",
            str(path),
            "--robot",
            "paper",
            "--backend",
            "python",
        ]
        + ["--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["robot"] == "paper"


def test_other_number_of_joints(tmp_path):
    """n = 5: a platform and one joint; lengths follow n, the default limits too."""
    text = (
        BASE.replace('q = [12, 9, 14, 0, "pi/4", 0, "pi/3"]', 'q = [12, 9, 14, 0, "pi/4"]')
        .replace("mu = [0, 0, 0, 0, 0, 0, 0]", "mu = [0, 0, 0, 0, 0]")
        .replace("K2 = [0, 0, 0, 0, 1.5, 1.75, 1.75]", "K2 = [0, 0, 0, 0, 1.5]")
        .replace('q_d = [0, "-pi/3", "3*pi/4"]', "q_d = [0]")
        .replace(
            "Omega = [0.85, 0.85, 0.8, 0.64, 0.8, 0.8, 0.8]", "Omega = [0.85, 0.85, 0.8, 0.64, 0.8]"
        )
        .replace("sigma_mu = [1, 1, 1, 1, 1, 1, 1]", "sigma_mu = [1, 1, 1, 1, 1]")
    )
    path = _write(tmp_path, text)
    sc = load_scenario(path, n=5)
    assert sc.n == 5 and sc.q_d == (0.0,) and sc.lower == (-18, -18, -3, -2.618, -4.71)
    with pytest.raises(AmgenInputError, match=re.escape(f"{path}: initial.q: must have 7 entries")):
        load_scenario(path)
