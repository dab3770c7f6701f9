"""Physics and cross-backend checks (amgen.checks.verify) on every bundled robot, each one a test.

The tolerances and their justification are in amgen/verify.py. 1000 random states with random
parameter values (so that two parameters with equal defaults cannot be swapped unnoticed).
"""

import numpy as np
import pytest

from amgen.checks import verify
from amgen.checks.backends import backend

STATES = 1000


@pytest.fixture(scope="module")
def verifiers():
    return {}


def _verifier(verifiers, robot):
    if robot.name not in verifiers:
        verifiers[robot.name] = verify.Verifier(robot, STATES, seed=1)
    return verifiers[robot.name]


@pytest.mark.parametrize("check", list(verify.CHECKS))
def test_check(verifiers, robot, check):
    result = verify.CHECKS[check](_verifier(verifiers, robot))
    assert result.passed, (
        f"{result.name}: {result.value:.3e} > {result.limit:.1e} ({result.detail})"
    )


def test_checks_detect_a_wrong_coriolis_matrix(verifiers, paper, monkeypatch):
    """The skew and energy checks are not vacuous: a Coriolis matrix 1 % too large fails both.
    (A transposed Christoffel matrix would still pass the skew check: Cbar + Cbar^T = Mbar_dot.)"""
    v = verify.Verifier(paper, 20, seed=2)
    module = v.python.module
    monkeypatch.setattr(
        module,
        "coriolis_matrix_bar",
        lambda q, qdot, pp, f=module.coriolis_matrix_bar: 1.01 * f(q, qdot, pp),
    )
    assert not v.skew_symmetry().passed
    monkeypatch.setattr(
        module,
        "coriolis_bar_qdot",
        lambda q, qdot, pp, f=module.coriolis_bar_qdot: 1.01 * f(q, qdot, pp),
    )
    assert not v.energy_conservation("joint").passed


def test_relative_error_sees_every_quantity():
    ref = {"M": np.eye(2), "g": np.zeros(2)}
    assert verify.relative_error({"M": np.eye(2), "g": np.array([0.0, 1e-3])}, ref) == (1e-3, "g")


def test_generated_python_c_and_cpp_agree_to_the_last_bit(robot):
    """The three generated backends print the same expressions in the same order of operations,
    ``prepare`` included (its parameters are placeholders shared by the backends while SymPy
    orders the terms), so at random parameters and 50 random states every output of every
    function is equal bit for bit. (Before the shared placeholders, C's ``p->I1`` and Python's
    ``I1`` sorted differently against the temporaries: hextilt had 30 of its 424 prepared
    constants off by an ulp, and the backends differed in the last bits.)"""
    rng = np.random.default_rng(4)
    values = verify.random_parameters(robot, rng)
    engines = {name: backend(name, robot, values) for name in ("python", "c", "cpp")}
    for q, mu in verify.random_states(robot, 50, rng):
        command = rng.uniform(-1, 1, robot.n)
        outputs = {name: engine.evaluate(q, mu, command) for name, engine in engines.items()}
        for key, value in outputs["python"].items():
            for other in ("c", "cpp"):
                assert np.array_equal(np.asarray(value), np.asarray(outputs[other][key])), (
                    other,
                    key,
                )
