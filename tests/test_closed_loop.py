"""Closed-loop behaviour (issue #3): backend agreement, reproducibility, the paper's analysis."""

import ctypes
import dataclasses
import math

import numpy as np
import pytest

from amgen import resources
from amgen.control.scenario import bundled_scenarios, load_scenario
from amgen.control.simulate import CLoop, run_columns, run_scenario, simulate
from amgen.model.description import bundled_robots, load_description
from amgen.runtime import loader

SCENARIOS = [name for name, _ in bundled_scenarios()]


@pytest.fixture(scope="module")
def paper():
    return load_description("paper")


@pytest.mark.parametrize("compensation", ["on", "off"])
@pytest.mark.parametrize("name", SCENARIOS)
def test_c_and_python_closed_loops_agree(name, compensation):
    """Ideal setting: max |C log - Python log| <= 1e-9 over the whole run (every column)."""
    python = run_scenario(name, None, "python", compensation, None)
    c = run_scenario(name, None, "c", compensation, None)
    assert python.columns == c.columns
    assert np.max(np.abs(python.log - c.log)) <= 1e-9


@pytest.mark.parametrize("compensation", ["on", "off"])
def test_python_loop_is_the_c_loop_to_the_last_bit(compensation):
    """The Python step loop does the C loop's floating-point operations in the C order (the
    plant's RK4 in floats, the generated float forms of the same expressions), so the ideal
    paper trajectory logs the same numbers bit for bit in both backends."""
    python = run_scenario("paper-trajectory", None, "python", compensation, None)
    c = run_scenario("paper-trajectory", None, "c", compensation, None)
    assert np.array_equal(python.log, c.log) and np.array_equal(python.true_xi, c.true_xi)
    assert np.array_equal(python.saturated, c.saturated)


@pytest.mark.parametrize("backend", ["python", "c"])
def test_ideal_runs_are_bit_reproducible(backend):
    first = run_scenario("paper-path", None, backend, "switch:20", None)
    second = run_scenario("paper-path", None, backend, "switch:20", None)
    assert np.array_equal(first.log, second.log)


def test_realistic_runs_are_seeded():
    a = run_scenario("paper-position-1", None, "c", "on", "realistic", seed=3)
    b = run_scenario("paper-position-1", None, "c", "on", "realistic", seed=3)
    c = run_scenario("paper-position-1", None, "c", "on", "realistic", seed=4)
    assert np.array_equal(a.log, b.log) and not np.array_equal(a.log, c.log)


def test_log_columns_are_the_contract():
    names = run_columns(7)
    assert names[:2] == ["t", "q0"] and names[-1] == "xi_d3" and len(names) == 1 + 4 * 7 + 2 * 4
    assert names[1 + 7 : 1 + 7 + 2] == ["mu0", "mu1"] and "mu_K6" in names and "mu_ref0" in names


@pytest.mark.parametrize("name", [n for n in SCENARIOS if n.startswith("paper-position")])
def test_position_control_converges_with_compensation(name):
    """Table 4, ideal: the end-effector within 1 cm of xi_d, the arm at q_d through the null
    space."""
    run = run_scenario(name, None, "c", "on", None)
    assert run.summary["final_position_error"] < 0.01
    assert run.summary["final_orientation_error"] < 0.01
    assert run.summary["max_final_joint_error"] < 0.01


def test_kinematic_only_residual_is_the_hover_offset(paper):
    """Without compensation the plant settles at mu = mu_ref - g(q) (C = I at rest), so the vertical
    channel keeps the error e with Gamma_z e / (sigma_z + |e|) = g_z (eq. 57): predicted exactly."""
    run = run_scenario("paper-position-4", None, "c", "off", None)
    s = run.scenario
    p = paper.defaults()
    g_z = (p["m_u"] + p["m1"] + p["m2"] + p["m3"]) * p["g0"] / p["Gp"][2]
    ratio = g_z / s.Gamma[2]
    predicted = s.sigma[2] * ratio / (1 - ratio)
    z_error = run.xi_d[-1, 2] - run.true_xi[-1, 2]
    assert z_error == pytest.approx(predicted, rel=0.02)


def _unsaturated(run, scenario, channel):
    """Instants whose command on this channel was not clamped (the analysis has no saturation)."""
    mu_ref = run.log[:, 1 + 3 * len(scenario.q0) + channel]
    return (mu_ref > scenario.lower[channel]) & (mu_ref < scenario.upper[channel])


def _fine(name, **changes):
    return dataclasses.replace(load_scenario(name), **changes)


def test_velocity_error_contracts_as_eq_80(paper):
    """With the Omega term on mu_K(k-1) - mu(k) (the reading under which the paper's eqs. 77-79
    hold with a zero-order hold), eps(k+1) = (I - Omega(k)) eps(k), eps(k) = mu_K(k-1) - mu(k).
    The plant is continuous, eq. 77 its Euler approximation: with T0 = 0.01 s against the 2 s
    horizontal time constant the mismatch per step is ~T0/(2 tau) = 0.25 %, so 1 % of the error."""
    scenario = _fine("paper-position-4", T0=0.01, duration=3.0, current_error=True)
    run = simulate(scenario, paper, "python", "on")
    n = paper.n
    mu = run.log[:, 1 + n : 1 + 2 * n]
    mu_K = run.log[:, 1 + 2 * n : 1 + 3 * n]
    eps = mu_K[:-1] - mu[1:]  # eps[k] = mu_K(k) - mu(k+1), the error of the command of instant k
    for i in (0, 1):  # v_f, v_l
        free = _unsaturated(run, scenario, i)[1:-1]  # the analysis has no saturation
        omega = scenario.Omega[i] / (scenario.sigma_mu[i] + np.abs(eps[:-1, i]))
        residual = np.abs(eps[1:, i] - (1 - omega) * eps[:-1, i])[free]
        assert (
            free.sum() > 100 and np.max(np.abs(eps[1:, i][free])) > 0.01
        )  # a real transient, checked
        assert np.max(residual) <= 0.01 * np.max(np.abs(eps[:, i]))


def test_literal_eq_78_gives_a_second_order_error_recursion(paper):
    """As printed (Omega on mu_K(k-1) - mu(k-1)) the zero-order hold delays the correction by one
    period: e(k+1) = e(k) - Omega e(k-1) + (second difference of mu_K), e = mu_K - mu."""
    scenario = _fine("paper-position-4", T0=0.01, duration=3.0)
    run = simulate(scenario, paper, "python", "on")
    n = paper.n
    e = run.log[:, 1 + 2 * n : 1 + 3 * n] - run.log[:, 1 + n : 1 + 2 * n]
    mu_K = run.log[:, 1 + 2 * n : 1 + 3 * n]
    for i in (0, 1):
        free = _unsaturated(run, scenario, i)[:-2] & _unsaturated(run, scenario, i)[1:-1]
        omega = scenario.Omega[i] / (scenario.sigma_mu[i] + np.abs(e[:-2, i]))
        predicted = (
            e[1:-1, i] - omega * e[:-2, i] + (mu_K[2:, i] - 2 * mu_K[1:-1, i] + mu_K[:-2, i])
        )
        assert free.sum() > 100
        assert np.max(np.abs(e[2:, i] - predicted)[free]) <= 0.01 * np.max(np.abs(e[:, i]))


@pytest.fixture(scope="module")
def control(paper):
    model = loader.python_module(paper)
    return model, loader.python_module(paper, "control"), model.prepare()


ROBOTS = bundled_robots()


@pytest.mark.parametrize("robot", ROBOTS)
def test_controllers_sc_forms_are_the_model_functions_to_rounding(robot):
    """The control step's sc forms (the sines and cosines of angle_trig, sums of angles by the
    angle-addition identities) against the model's functions (libm at each rounded sum): xi, J
    and the compensation's M, C mu, g at 500 random states, angles within 2 pi.

    The bound: libm's sine of a rounded sum of two angles within 4 pi is off the exact one by at
    most half an ulp of the sum (8.9e-16); the identity's products and sum by two ulps (4.4e-16).
    The entries are sums of a few such products with the robot's lengths and masses, so 1e-14 of
    1 + max |entry| bounds the difference with a factor ~10 to spare (3.3e-16 measured). A wrong
    identity (sin(a - b) for sin(a + b)) is off by order 1."""
    desc = load_description(robot)
    model, control = loader.python_module(desc), loader.python_module(desc, "control")
    pp = model.prepare()
    rng = np.random.default_rng(11)
    for _ in range(500):
        q = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-2 * np.pi, 2 * np.pi, desc.n - 3)])
        mu = rng.uniform(-2, 2, desc.n)
        sc = control.angle_trig(q)
        n = desc.n  # sc: libm's sine and cosine of each angle (the yaw q[3] at least), else 0
        assert sc[3] == math.sin(q[3]) and sc[n + 3] == math.cos(q[3])
        pairs = zip(sc, sc[n:], q)
        assert all(s in (0.0, math.sin(v)) and c in (0.0, math.cos(v)) for s, c, v in pairs)
        fused = model.fused_terms(q, mu, pp)
        pairs = [
            (control.task_pose_sc(q, sc, pp), model.task_pose(q, pp)),
            (model._task_jacobian(q.tolist(), sc, pp.k), model.task_jacobian(q, pp)),
            *zip(model._fused_terms(q.tolist(), mu.tolist(), sc, pp.k), fused[2:5]),
        ]
        for got, want in pairs:
            scale = 1 + np.max(np.abs(want))
            assert np.max(np.abs(np.array(got) - want)) <= 1e-14 * scale


@pytest.mark.parametrize("robot", ROBOTS)
def test_sc_controllers_are_the_wrappers_and_the_c_ones_to_the_last_bit(robot):
    """The controllers that take the shared sines and cosines (``kinematic_control_sc``,
    ``dynamic_compensation_sc``: what a control step calls once it has ``angle_trig``) against
    the entry points that compute them, in Python, and against the C ones, at 200 random states
    (the compensation's state carried through the calls; damping and a secondary task on): equal
    bit for bit, outputs and state. The step loops call the sc ones: this keeps the others true."""
    desc = load_description(robot)
    n = desc.n
    model, ctl = loader.python_module(desc), loader.python_module(desc, "control")
    pp, cpp = model.prepare(), loader.CModel(desc).prepare(desc.defaults())
    c = loader.CControl(desc)
    gains = {"Gamma": [1.0, 1.2, 0.8, 0.5], "sigma": [0.5] * 4, "K2": [0.0] * 4 + [0.3] * (n - 4)}
    gains.update(q_d=[0.2] * (n - 4), damping=0.01)
    compensation = {"Omega": [2.0] * n, "sigma": [0.5] * n, "T0": 0.1}
    c_kin = c.struct("KinematicGains", **gains)
    c_comp = c.struct("CompensationGains", current_error=0, **compensation)
    c_state = c.struct("CompensationState")
    kin, comp = (pp, *gains.values()), (pp, *compensation.values())
    wrapped, shared = ctl.CompensationState(), ctl.CompensationState()
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-np.pi, np.pi, n - 3)])
        mu, xi_d, v_d = rng.uniform(-2, 2, n), rng.uniform(-3, 3, 4), rng.uniform(-1, 1, 4)
        sc = ctl.angle_trig(q)
        xi = ctl.task_pose_sc(q, sc, pp)
        assert np.array_equal(c.task_pose_sc(cpp, q, sc), xi)
        mu_K, mu_h = ctl.kinematic_control_sc(*kin, q, sc, xi, xi_d, v_d)
        for other in (
            ctl.kinematic_control(*kin, q, xi_d, v_d),
            c.kinematic_control_sc(cpp, c_kin, q, sc, xi, xi_d, v_d),
            c.kinematic_control(cpp, c_kin, q, xi_d, v_d),
        ):
            assert np.array_equal(other[0], mu_K) and np.array_equal(other[1], mu_h)
        mu_D = ctl.dynamic_compensation_sc(*comp, shared, q, sc, mu, mu_K)
        assert np.array_equal(ctl.dynamic_compensation(*comp, wrapped, q, mu, mu_K), mu_D)
        assert np.array_equal(
            c.dynamic_compensation_sc(cpp, c_comp, c_state, q, sc, mu, mu_K), mu_D
        )
        assert (wrapped.mu_K_prev, wrapped.mu_prev) == (shared.mu_K_prev, shared.mu_prev)
        assert (
            list(c_state.mu_K_prev) == shared.mu_K_prev and list(c_state.mu_prev) == shared.mu_prev
        )


def test_python_controllers_name_a_vector_of_the_wrong_length(control):
    """A vector of another length is a ValueError naming the function and the argument (not an
    IndexError from the middle of the generated arithmetic)."""
    model, ctl, pp = control
    s = load_scenario("paper-position-1")
    q = np.array(s.q0)
    sc, kin = ctl.angle_trig(q), (pp, s.Gamma, s.sigma, s.K2, s.q_d, 0.0)
    with pytest.raises(ValueError, match=r"kinematic_control: xi_d: needs 4 entries, got 3"):
        ctl.kinematic_control(*kin, q, np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match=r"kinematic_control: sc: needs 14 entries, got 7"):
        ctl.kinematic_control_sc(*kin, q, sc[:7], np.zeros(4), np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError, match=r"dynamic_compensation: mu: needs 7 entries, got 6"):
        state = ctl.CompensationState()
        ctl.dynamic_compensation(pp, s.Omega, s.sigma_mu, s.T0, state, q, np.zeros(6), q)
    with pytest.raises(ValueError, match=r"plant_step: q: needs 7 entries, got 8"):
        ctl.plant_step(pp, np.zeros(7), np.zeros(7), 0.1, 10, np.zeros(8), np.zeros(7))
    with pytest.raises(ValueError, match=r"saturate: command: needs 7 entries, got 1"):
        ctl.saturate(s.lower, s.upper, [0.0])


def test_task_error_contracts_as_eq_66(control):
    """J mu_K = v_d + Gamma(k) xi~ exactly (J J^+ = I, J mu_h = 0), so the Euler kinematics (eq. 56)
    with v_d = (xi_d(k+1) - xi_d(k)) / T0 give xi~(k+1) = (I - T0 Gamma(k)) xi~(k) (eq. 66)."""
    model, ctl, pp = control
    s = load_scenario("paper-trajectory")
    reference = s.make_reference()
    q = np.array(s.q0)
    T0 = s.T0
    for k in range(50):
        xi = model.task_pose(q, pp)
        xi_d, _ = reference.at(k * T0, xi)
        xi_next, _ = reference.at((k + 1) * T0, xi)
        v_d = (xi_next - xi_d) / T0
        mu_K, _ = ctl.kinematic_control(pp, s.Gamma, s.sigma, s.K2, s.q_d, 0.0, q, xi_d, v_d)
        e = xi_d - xi
        e[3] = ctl.wrap_angle(e[3])
        Gamma = np.array(s.Gamma) / (np.array(s.sigma) + np.abs(e))
        J = model.task_jacobian(q, pp)
        np.testing.assert_allclose(J @ mu_K, v_d + Gamma * e, rtol=0, atol=1e-11)
        e_next = xi_next - (xi + T0 * J @ mu_K)
        np.testing.assert_allclose(e_next, (1 - T0 * Gamma) * e, rtol=0, atol=1e-11)
        q = q + T0 * model.coordinate_rates(q, mu_K, pp)  # move on to new states


def test_null_space_term_does_not_move_the_end_effector(control):
    model, ctl, pp = control
    s = load_scenario("paper-position-1")
    rng = np.random.default_rng(5)
    for _ in range(100):
        q = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-np.pi, np.pi, 4)])
        _, mu_h = ctl.kinematic_control(
            pp, s.Gamma, s.sigma, s.K2, s.q_d, 0.0, q, np.zeros(4), np.zeros(4)
        )
        assert np.linalg.norm(mu_h) > 1e-3  # a real secondary-task motion ...
        assert np.max(np.abs(model.task_jacobian(q, pp) @ mu_h)) < 1e-12  # ... invisible to xi


def test_c_controller_rejects_non_finite_and_keeps_state(paper):
    s = load_scenario("paper-position-1")
    loop = CLoop(paper, s, paper.defaults(), paper.defaults())
    q, mu = np.array(s.q0), np.zeros(7)
    mu_K, _ = loop.kinematic(q, np.array([2, 3, 2, 0.5]), np.zeros(4))
    loop.compensation(q, mu, mu_K)
    before = bytes(loop.state)
    bad = q.copy()
    bad[2] = math.nan
    ptr = loop.control.pointer
    out = np.full(7, 7.0)
    status = loop.control.function("dynamic_compensation")(
        ctypes.byref(loop.ctrl_pp),
        ctypes.byref(loop.comp_gains),
        ctypes.byref(loop.state),
        ptr(bad),
        ptr(mu),
        ptr(mu_K),
        ptr(out),
    )
    assert status == 1 and bytes(loop.state) == before and np.all(out == 7.0)
    xi_d = np.array([2, 3, math.inf, 0.5])
    status = loop.control.function("kinematic_control")(
        ctypes.byref(loop.ctrl_pp),
        ctypes.byref(loop.kin_gains),
        ptr(q),
        ptr(xi_d),
        ptr(np.zeros(4)),
        ptr(out),
        None,
    )
    assert status == 1 and np.all(out == 7.0)
    q_plant, mu_plant = q.copy(), mu.copy()
    delta = np.zeros(7)
    status = loop.control.function("plant_step")(
        ctypes.byref(loop.plant_pp),
        ptr(np.full(7, math.nan)),
        ptr(delta),
        ctypes.c_double(0.1),
        ctypes.c_int(10),
        ptr(q_plant),
        ptr(mu_plant),
    )
    assert status == 1 and np.array_equal(q_plant, q)


def test_python_controllers_reject_non_finite_as_the_c_ones(control):
    """The C functions' checks in the generated Python: non-finite inputs (and a bad substep
    count) raise before anything is computed; the compensation state is kept."""
    model, ctl, pp = control
    s = load_scenario("paper-position-1")
    q, mu = np.array(s.q0), np.zeros(7)
    mu_K, _ = ctl.kinematic_control(pp, s.Gamma, s.sigma, s.K2, s.q_d, 0.0, q, q[:4], np.zeros(4))
    state = ctl.CompensationState()
    ctl.dynamic_compensation(pp, s.Omega, s.sigma_mu, s.T0, state, q, mu, mu_K)
    before = (list(state.mu_K_prev), list(state.mu_prev))
    bad = q.copy()
    bad[2] = math.nan
    with pytest.raises(ValueError, match="non-finite input"):
        ctl.dynamic_compensation(pp, s.Omega, s.sigma_mu, s.T0, state, bad, mu, mu_K)
    assert (state.mu_K_prev, state.mu_prev) == before
    with pytest.raises(ValueError, match="non-finite input"):
        ctl.kinematic_control(pp, s.Gamma, s.sigma, s.K2, s.q_d, 0.0, q, bad[:4], np.zeros(4))
    with pytest.raises(ValueError, match="non-finite command"):
        ctl.saturate(s.lower, s.upper, np.full(7, math.nan))
    with pytest.raises(ValueError, match="non-finite input"):
        ctl.plant_step(pp, np.full(7, math.nan), np.zeros(7), 0.1, 10, q, mu)
    with pytest.raises(ValueError, match="substeps"):
        ctl.plant_step(pp, np.zeros(7), np.zeros(7), 0.1, 0, q, mu)
    with pytest.raises(ValueError, match="non-finite acceleration"):
        ctl.plant_step(pp, np.full(7, 1e308), np.full(7, 1e308), 0.1, 10, q, mu)


def test_damped_least_squares_trades_accuracy_for_a_smaller_command(control):
    """damping > 0: J^T (J J^T + damping^2 I)^-1 -- a smaller command that no longer solves J mu = r
    exactly (for arms that can lose rank; the paper robot's platform columns keep J at full
    rank)."""
    model, ctl, pp = control
    s = load_scenario("paper-position-1")
    q = np.array(s.q0)
    xi_d, v_d = np.array([2.0, 3.0, 2.0, 0.5]), np.zeros(4)
    zero_K2 = (0.0,) * 7  # no secondary task: compare the particular solutions only
    exact, _ = ctl.kinematic_control(pp, s.Gamma, s.sigma, zero_K2, s.q_d, 0.0, q, xi_d, v_d)
    damped, _ = ctl.kinematic_control(pp, s.Gamma, s.sigma, zero_K2, s.q_d, 0.5, q, xi_d, v_d)
    J = model.task_jacobian(q, pp)
    assert np.linalg.norm(damped) < np.linalg.norm(exact)
    assert np.linalg.norm(J @ damped - J @ exact) > 1e-3


def test_python_projection_is_the_damped_least_squares_of_numpy(control):
    """The generated Python's written-out Gram factor and projection (the C code's gram, project
    and am_cholesky_solve, operation for operation) against numpy's dense algebra at random
    Jacobians: L L^T = J J^T + damping^2 I and v - J^T (J J^T + damping^2 I)^-1 (J v - r), within
    1e-12 of the largest entry. The Gram matrices here have a condition number below 200, so the
    Cholesky solve (backward stable) and numpy's are each off by a few times 200 x 4 x 2.2e-16 =
    1.8e-13 at most (measured: 4e-16 and 3.5e-15); a term dropped or a wrong index is off by far
    more. A Gram matrix that is not positive definite, or not finite, raises as the C code
    returns an error."""
    _, ctl, _ = control
    rng = np.random.default_rng(5)
    for damping in (0.0, 0.3):
        for _ in range(20):
            J = rng.uniform(-1, 1, (4, 7))
            r, v = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 7)
            A = J @ J.T + damping**2 * np.eye(4)
            assert np.linalg.cond(A) < 200
            flat = ctl._gram_factor(J.tolist(), damping)
            L = np.zeros((4, 4))
            L[np.tril_indices(4)] = flat
            assert np.max(np.abs(L @ L.T - A)) <= 1e-12 * np.max(np.abs(A))
            out = np.array(ctl._project(J.tolist(), flat, r.tolist(), v.tolist()))
            expected = v - J.T @ np.linalg.solve(A, J @ v - r)
            assert np.max(np.abs(out - expected)) <= 1e-12 * np.max(np.abs(expected))
    rank_deficient = np.zeros((4, 7))
    rank_deficient[:3, :3] = np.eye(3)
    with pytest.raises(ValueError, match="not positive definite"):
        ctl._gram_factor(rank_deficient.tolist(), 0.0)
    assert ctl._gram_factor(rank_deficient.tolist(), 0.5)[-1] == 0.5  # damping^2 on the diagonal
    rank_deficient[3, 0] = math.inf
    with pytest.raises(ValueError, match="non-finite matrix"):
        ctl._gram_factor(rank_deficient.tolist(), 0.0)


def test_firmware_style_c_loop_matches_the_simulator(tmp_path):
    """examples/position_hold.c runs the cascade in C alone; its final pose is the simulator's
    (the same functions, the same order: equal to the last bit). Built with the repository's
    top-level CMake project, as a user of a checkout would."""
    import subprocess

    root = resources.checkout()
    build_dir = tmp_path / "build"
    for command in (
        ["cmake", "-S", str(root), "-B", str(build_dir), "-DCMAKE_BUILD_TYPE=Release"],
        ["cmake", "--build", str(build_dir), "--target", "am_example_position_hold"],
    ):
        subprocess.run(command, capture_output=True, text=True, check=True)
    executable = next(build_dir.rglob("am_example_position_hold"))
    out = subprocess.run(
        [str(executable)], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    xi = np.array([float(v) for v in out[0].split()])
    run = run_scenario("paper-position-4", None, "c", "on", None)
    assert np.array_equal(xi, run.true_xi[-1])
    assert float(out[1].split()[2]) < 0.01
