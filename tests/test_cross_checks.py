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


def test_energy_check_halves_the_step_only_for_the_integrators_own_drift():
    """A harmonic oscillator of 50 rad/s: RK4's amplification per step is |R(i w h)|^2 = 1 -
    (wh)^6/72 + (wh)^8/576 exactly, so the drift over 1 s is 2.2e-7 at 1 ms, above the limit,
    and 6.8e-9 at 0.5 ms, where the check stops (tolerance: the rounding of 2000 steps, about
    1e-14 of an energy of 1, is 2e-6 of that drift). A damped one, x'' = -x - c x' from (1, 1),
    loses c (1 + cos 2) / 2 = 2.9e-7 of its energy in 1 s (to first order in c = 1e-6) at any step:
    it stops after one halving, failing."""
    w = 50.0

    def energy(x):
        return 0.5 * (w**2 * x[0] ** 2 + x[1] ** 2)

    x0 = np.array([1 / w, 1.0])
    drift, dt = verify._energy_drift(lambda x: np.array([x[1], -(w**2) * x[0]]), energy, x0)
    y = w * dt
    assert dt == 5e-4 and drift < verify.LIMITS["energy"]
    assert drift == pytest.approx(1 - (1 - y**6 / 72 + y**8 / 576) ** 2000, rel=1e-4)
    w = 1.0
    drift, dt = verify._energy_drift(
        lambda x: np.array([x[1], -x[0] - 1e-6 * x[1]]), energy, np.array([1.0, 1.0])
    )
    assert dt == 5e-4 and drift == pytest.approx(1e-6 * (1 + np.cos(2)) / 2, rel=1e-5)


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
