"""``amgen eval``: the JSON contract, agreement of the five backends through it, bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from amgen.checks.backends import BACKENDS, EVAL_KEYS


def run_eval(request, *args, text=None):
    command = [sys.executable, "-m", "amgen.cli", "eval", *args, "--input", "-"]
    return subprocess.run(
        command,
        input=text if text is not None else json.dumps(request),
        capture_output=True,
        text=True,
    )


REQUEST = {
    "params": {"m3": 0.2, "Gd": [2e4, 2e4, 2.5e3, 10.0, 100.0, 110.0, 120.0]},
    "states": [
        {"q": [1, 2, 3, 0.4, -0.3, 0.7, 1.1], "mu": [0.5, -0.2, 0.1, 0.3, -0.4, 0.6, 0.2]},
        {"q": [0, 0, 0, 0, 0, 0, 0], "mu": [0, 0, 0, 0, 0, 0, 0]},
    ],
}


@pytest.fixture(scope="module")
def answers():
    out = {}
    for name in BACKENDS:
        result = run_eval(REQUEST, "--backend", name)
        assert result.returncode == 0, result.stderr
        out[name] = json.loads(result.stdout)
    return out


def test_output_contract(answers):
    answer = answers["c"]
    assert set(answer) == {"params", "results"}
    assert answer["params"]["m3"] == 0.2 and answer["params"]["m2"] == 0.30  # default filled in
    assert list(answer["params"]) == [
        "m_u",
        "I_u",
        "m1",
        "m2",
        "m3",
        "I1",
        "I2",
        "I3",
        "l1",
        "l2",
        "l3",
        "g0",
        "Gp",
        "Gb",
        "Gd",
    ]
    shapes = {
        "xi": (4,),
        "J": (4, 7),
        "T": (7, 7),
        "T_dot": (7, 7),
        "Mbar": (7, 7),
        "Cbar": (7, 7),
        "gbar": (7,),
        "M": (7, 7),
        "C": (7, 7),
        "g": (7,),
    }
    for result in answer["results"]:
        assert set(result) == set(EVAL_KEYS)
        for key, shape in shapes.items():
            assert np.array(result[key]).shape == shape


@pytest.mark.parametrize("name", [b for b in BACKENDS if b != "sympy"])
def test_backends_agree_through_cli(answers, name):
    for ours, ref in zip(answers[name]["results"], answers["sympy"]["results"]):
        for key in EVAL_KEYS:
            a, b = np.array(ours[key]), np.array(ref[key])
            assert np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1.0), key


def test_paper_values_at_rest(answers):
    """At q = 0, mu = 0: the end-effector hangs below the platform and C = Gp^-1 Gb = I."""
    rest = answers["python"]["results"][1]
    p = answers["python"]["params"]
    assert np.allclose(rest["xi"], [0, 0, -(p["l1"] + p["l2"] + p["l3"]), 0])
    assert np.allclose(rest["C"], np.eye(7))
    total = p["m_u"] + p["m1"] + p["m2"] + p["m3"]
    assert np.isclose(rest["g"][2], total * p["g0"] / p["Gp"][2])


@pytest.mark.parametrize(
    "text,phrase",
    [
        ("{", "not valid JSON"),
        (
            '{"states": [{"q": [0,0,0,0,0,0,NaN], "mu": [0,0,0,0,0,0,0]}]}',
            "NaN is not a number JSON allows",
        ),
        (
            '{"states": [{"q": [0,0,0,0,0,0], "mu": [0,0,0,0,0,0,0]}]}',
            "states[0].q: must be a list of 7 numbers",
        ),
        (
            '{"states": [{"q": [0,0,0,0,0,0,"a"], "mu": [0,0,0,0,0,0,0]}]}',
            "states[0].q[6]: must be a finite number",
        ),
        (
            '{"states": [{"q": [0,0,0,0,0,0,1e999], "mu": [0,0,0,0,0,0,0]}]}',
            "states[0].q[6]: must be a finite number",
        ),
        (
            '{"params": {"mass": 1}, "states": [{"q": [0,0,0,0,0,0,0], "mu": [0,0,0,0,0,0,0]}]}',
            "params.mass: unknown parameter",
        ),
        (
            '{"params": {"Gp": [1, 2]}, "states": [{"q": [0,0,0,0,0,0,0], "mu": [0,0,0,0,0,0,0]}]}',
            "params.Gp: must be a list of 7",
        ),
        (
            '{"params": {"m1": -1}, "states": [{"q": [0,0,0,0,0,0,0], "mu": [0,0,0,0,0,0,0]}]}',
            "params.m1: must be finite and > 0",
        ),
        ('{"states": []}', "non-empty list"),
        ('{"states": [{"q": [0,0,0,0,0,0,0]}]}', "exactly the keys"),
        ('{"state": []}', "unknown key 'state'"),
        ("[1, 2]", "must be a JSON object"),
    ],
)
def test_malformed_input_exit_2(text, phrase):
    result = run_eval(None, "--backend", "python", text=text)
    assert result.returncode == 2
    assert phrase in result.stderr, result.stderr
    assert result.stderr.startswith("amgen: error: <stdin>") and "Traceback" not in result.stderr
    assert result.stdout == ""


def test_missing_input_file(tmp_path):
    command = [
        sys.executable,
        "-m",
        "amgen.cli",
        "eval",
        "--backend",
        "c",
        "--input",
        str(tmp_path / "nope.json"),
    ]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 2 and "cannot read" in result.stderr


def test_other_robot_through_cli():
    request = {"states": [{"q": [0.0] * 8, "mu": [0.1] * 8}]}
    result = run_eval(request, "--robot", "arm4dof", "--backend", "c")
    assert result.returncode == 0, result.stderr
    assert np.array(json.loads(result.stdout)["results"][0]["M"]).shape == (8, 8)
