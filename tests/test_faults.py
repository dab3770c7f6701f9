"""Issue 10, part 5: the C control step under fault (README: "The controller under fault").

The loop here is the firmware's: kinematic controller, dynamic compensation, saturation, plant,
all generated C (through ctypes); a step whose controller returns an error holds the last safe
command, as examples/position_hold.c's fault handling does."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from amgen.control.scenario import bundled_scenarios, load_scenario
from amgen.control.simulate import CLoop, simulate
from amgen.model.description import load_description
from amgen.model.parameters import resolve_parameters


def setup(name="paper-position-1", damping=None):
    scenario = load_scenario(name)
    if damping is not None:
        import dataclasses

        scenario = dataclasses.replace(scenario, damping=damping)
    desc = load_description(scenario.robot)
    plant = resolve_parameters(desc, None)
    return scenario, desc, CLoop(desc, scenario, plant, plant)


def compensation_status(loop, q, mu, mu_K):
    """The raw C call: (status, mu_D), mu_D untouched (NaN-filled) on error."""
    c = loop.control
    q, mu, mu_K = (c.array(v) for v in (q, mu, mu_K))
    mu_D = np.full(c.n, np.nan)
    status = c.function("dynamic_compensation")(
        ctypes.byref(loop.ctrl_pp),
        ctypes.byref(loop.comp_gains),
        ctypes.byref(loop.state),
        c.pointer(q),
        c.pointer(mu),
        c.pointer(mu_K),
        c.pointer(mu_D),
    )
    return status, mu_D


def closed_loop(loop, scenario, read=lambda k, q, mu: (q, mu), steps=None):
    """Firmware loop; ``read`` is the sensor (faults go there). Returns per-step true pose,
    reference, command and the number of held commands."""
    reference = scenario.make_reference()
    n = len(scenario.q0)
    q, mu = np.array(scenario.q0, float), np.array(scenario.mu0, float)
    steps = steps or int(round(scenario.duration / scenario.T0)) + 1
    held, poses, refs, commands, statuses = 0, [], [], [], []
    mu_ref = np.zeros(n)
    for k in range(steps):
        q_read, mu_read = read(k, q.copy(), mu.copy())
        xi = loop.task_pose(q_read)
        xi_d, _ = reference.at(k * scenario.T0, xi)
        try:
            mu_K, _ = loop.kinematic(q_read, xi_d, np.zeros(4))
            status, mu_D = compensation_status(loop, q_read, mu_read, mu_K)
        except RuntimeError:
            status = -1
        statuses.append(status)
        if status == 0:
            mu_ref, _ = loop.saturate(mu_D)
        else:
            held += 1  # hold the last safe command
        commands.append(mu_ref.copy())
        q, mu = loop.plant(q, mu, mu_ref, np.zeros(n))
        poses.append(loop.task_pose(q))
        refs.append(xi_d)
    return {
        "xi": np.array(poses),
        "xi_d": np.array(refs),
        "mu_ref": np.array(commands),
        "held": held,
        "status": statuses,
    }


def position_error(run):
    return np.linalg.norm(run["xi"][:, :3] - run["xi_d"][:, :3], axis=1)


def test_singular_arm_configuration_with_damping_keeps_commands_bounded():
    """At configurations where the arm's own Jacobian loses rank (links aligned), the damped
    least-squares command obeys |mu_K| <= |mu_0| + |r - J mu_0| / (2 damping) even for task
    errors of kilometres; the platform columns keep J J^T invertible, so damping 0 stays finite."""
    scenario, desc, loop = setup(damping=0.2)
    _, _, exact = setup(damping=0.0)
    J_of = lambda q: loop.model.call("task_jacobian", (q,), loop.ctrl_pp)[0].reshape(4, desc.n)
    checked = 0
    for q5 in (0.0, 1e-9, -1e-6, np.pi):
        for q6 in (0.0, 1e-12):
            q = np.array([1.0, -2.0, 5.0, 0.3, 0.7, q5, q6])
            arm = np.linalg.svd(J_of(q)[:3, 4:], compute_uv=False)
            if arm[-1] > 1e-3 * arm[0]:
                continue  # not singular for the arm
            for scale in (1.0, 1e3):
                xi_d = loop.task_pose(q) + scale * np.array([1.0, -1.0, 2.0, 0.0])
                mu_K, _ = loop.kinematic(q, xi_d, np.zeros(4))
                mu_exact, _ = exact.kinematic(q, xi_d, np.zeros(4))
                assert np.all(np.isfinite(mu_K)) and np.all(np.isfinite(mu_exact))
                xi = loop.task_pose(q)
                e = xi_d - xi
                r = np.array(scenario.Gamma) / (np.array(scenario.sigma) + np.abs(e)) * e
                mu0 = np.zeros(desc.n)
                mu0[4:] = np.array(scenario.K2[4:]) * np.tanh(np.array(scenario.q_d) - q[4:])
                bound = np.linalg.norm(mu0) + np.linalg.norm(r - J_of(q) @ mu0) / (2 * 0.2)
                assert np.linalg.norm(mu_K) <= bound * (1 + 1e-12)
                checked += 1
    assert checked >= 4


def test_a_state_jump_of_metres_in_one_sample():
    """A sensor glitch of 5 m in x, y, z for one sample: the command stays within the limits, the
    true pose moves at most one period at the velocity limit, and the run ends as without it."""
    scenario, _, loop = setup()
    clean = closed_loop(loop, scenario)
    _, _, loop = setup()
    glitch = 1200

    def read(k, q, mu):
        if k == glitch:
            q[:3] += 5.0
        return q, mu

    run = closed_loop(loop, scenario, read)
    lower, upper = np.array(scenario.lower), np.array(scenario.upper)
    assert np.all(run["mu_ref"] >= lower) and np.all(run["mu_ref"] <= upper)
    jump = np.linalg.norm(run["xi"][glitch, :3] - clean["xi"][glitch, :3])
    assert 0 < jump <= scenario.T0 * np.linalg.norm(np.maximum(-lower[:3], upper[:3])) + 1e-9
    assert position_error(clean)[-1] < 0.01 and position_error(run)[-1] < 0.01
    assert run["held"] == 0


def test_nan_measured_velocity_is_an_error_and_the_last_command_is_held():
    scenario, _, loop = setup()
    bad = set(range(800, 805))

    def read(k, q, mu):
        if k in bad:
            mu[2] = np.nan
        return q, mu

    q = np.array(scenario.q0, float)
    mu_K, _ = loop.kinematic(q, np.zeros(4), np.zeros(4))
    before = bytes(loop.state)
    status, mu_D = compensation_status(loop, q, np.full(7, np.nan), mu_K)
    assert status == 1 and bytes(loop.state) == before and np.all(np.isnan(mu_D))
    run = closed_loop(loop, scenario, read)
    assert run["held"] == len(bad)
    assert [run["status"][k] for k in sorted(bad)] == [1] * len(bad)
    assert all(np.array_equal(run["mu_ref"][k], run["mu_ref"][min(bad) - 1]) for k in bad)
    assert np.all(np.isfinite(run["mu_ref"])) and position_error(run)[-1] < 0.01


def scaled(plant, factor, names):
    """The parameters starting with one of ``names`` in the controller's model times factor."""
    return {
        k: (list(np.array(v) * factor) if isinstance(v, list) else v * factor)
        if k.startswith(names)
        else v
        for k, v in plant.items()
    }


# (parameters scaled, bound on the final position error as a fraction of the initial one, and in
# metres): with the inertial parameters off, the wrong gravity term leaves a steady offset of a
# few cm; with the actuator terms Gb, Gd x2 as well the position runs are still 5-7 m away after
# 300 s (bounded and approaching, not converged: README, "The controller under fault").
CASES = {
    "inertial": (("m", "I"), 0.01, 0.1),
    "inertial+actuator": (("m", "I", "Gb", "Gd"), 0.5, 10.0),
}


@pytest.mark.parametrize("what", sorted(CASES))
@pytest.mark.parametrize("factor", [2.0, 0.5])
@pytest.mark.parametrize("name", [name for name, _ in bundled_scenarios()])
def test_model_parameters_off_by_a_factor_of_two_keep_the_loop_bounded(name, factor, what):
    names, fraction, final_bound = CASES[what]
    scenario = load_scenario(name)
    desc = load_description(scenario.robot)
    plant = resolve_parameters(desc, None)
    run = simulate(scenario, desc, "c", controller=scaled(plant, factor, names))
    error = np.linalg.norm(run.true_xi[:, :3] - run.xi_d[:, :3], axis=1)
    n = desc.n
    commands = run.log[:, 1 + 3 * n : 1 + 4 * n]
    assert np.all(np.isfinite(run.log))
    assert np.all(commands >= np.array(scenario.lower))
    assert np.all(commands <= np.array(scenario.upper))
    assert error.max() <= error[0] + 0.5  # never much farther than at the start
    assert error[-1] < min(final_bound, max(fraction * error[0], 0.1)), (error[-1], error[0])
