"""Identification beyond the paper (issue #9): input delay, outliers, placeholder sample, the
exactly filtered regressor, methods, validation on several logs, the delay in simulate."""

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require

from amgen.control.scenario import load_scenario
from amgen.control.simulate import simulate
from amgen.errors import AmgenInputError
from amgen.identification.excitation import excitation, record
from amgen.identification.fit import Options, identify, model_from_theta
from amgen.identification.structure import delayed_held_filter, drop_placeholder
from amgen.identification.validation import fit_percent, predict
from amgen.logs import Log, read_log, write_log
from amgen.model.description import load_description
from amgen.runtime import loader
from amgen.runtime.delay import DelayLine

CLI = [sys.executable, "-m", "amgen.cli"]
REAL_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "flight_ident_1.csv"
NO_DELAY = Options(delay="none", loss="linear")
ROBOT = ["--robot", "hexacopter-flight"]
PLATFORM_DELAY = [0.1] * 4 + [0.0] * 3


@pytest.fixture(scope="module")
def flight():
    return load_description("hexacopter-flight")


def model_errors(desc, log, theta, states=100, row=None):
    """max over random states (within the log's range) of max|A_hat - A| / max|A|, A = M, C mu, g
    (only the model's row ``row``, if given)."""
    module = loader.python_module(desc)
    pp = module.prepare(desc.defaults())
    rng = np.random.default_rng(0)
    lo, hi, top = log.q.min(axis=0), log.q.max(axis=0), np.abs(log.mu).max(axis=0)
    worst = {"M": 0.0, "C_mu": 0.0, "g": 0.0}
    for _ in range(states):
        q, mu = rng.uniform(lo, hi), rng.uniform(-top, top)
        identified = model_from_theta(module, pp, q, mu, theta)
        true = module.mass_matrix(q, pp), module.coriolis_mu(q, mu, pp), module.gravity(q, pp)
        for key, a, b in zip(worst, identified, true):
            if row is not None:
                a, b = a[row], b[row]
            worst[key] = max(worst[key], float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    return worst


# ---------------------------------------------------------------------------------------------
# Building blocks, against independent formulas


def test_delay_line_pieces():
    """T0 = 0.1 s, delays 0.1 s (one period), 0.05 s (half a period), 0: in period k channel 0
    applies u(k-1), channel 1 u(k-1) for the first half and u(k) for the second, channel 2 u(k)."""
    line = DelayLine([0.1, 0.05, 0.0], 0.1, 10)
    u = [np.array([1.0, 2.0, 3.0]) * (k + 1) for k in range(3)]
    line.pieces(u[0])
    line.pieces(u[1])
    pieces = line.pieces(u[2])
    assert [(round(d, 12), s) for d, s, _ in pieces] == [(0.05, 5), (0.05, 5)]
    assert pieces[0][2] == [2.0, 4.0, 9.0] and pieces[1][2] == [2.0, 6.0, 9.0]
    first = DelayLine([0.1, 0.05, 0.0], 0.1, 10).pieces(u[0])  # before the log: the first command
    assert first[0][2] == [1.0, 2.0, 3.0]
    assert DelayLine([0.0] * 3, 0.1, 10).pieces(u[0]) == [(0.1, 10, [1.0, 2.0, 3.0])]


def test_delayed_held_filter_is_the_step_response():
    """A step from 0 to 1 at t = 0.3 delayed by 0.25 s through (lam / (s + lam))^2: the closed form
    1 - (1 + lam tau) exp(-lam tau), tau = t - 0.55 (zero before)."""
    t = np.arange(0, 3, 0.1)
    u = (t >= 0.3 - 1e-12).astype(float)[:, None]
    lam = 2.5
    y = delayed_held_filter(t, u, lam, 0.25)[:, 0]
    tau = np.maximum(t - 0.55, 0)
    assert np.max(np.abs(y - (1 - (1 + lam * tau) * np.exp(-lam * tau)))) < 1e-14


def test_placeholder_first_sample_dropped_but_a_real_start_kept(flight):
    t, u = excitation(flight.n, 10.0, 0.1, "ident", seed=3)
    log = record(flight, t, u, flight.defaults())  # starts from rest at the origin: a real sample
    assert len(drop_placeholder(log).t) == len(log.t)
    q = log.q.copy()
    q[1:] += np.array([0, 0, 0, -1.66, -1.03, 1.59, 0.80])  # the real flight's first pose
    mu = log.mu.copy()
    q[0], mu[0] = 0.0, 0.0
    dropped = drop_placeholder(Log("x", t, q, mu, u))
    assert len(dropped.t) == len(t) - 1 and dropped.t[0] == t[1]
    assert any("placeholder" in note for note in dropped.notes)


# ---------------------------------------------------------------------------------------------
# Noise-free accuracy and the delay


@pytest.mark.parametrize(
    "T0,duration,seed,limit,options",
    [
        (0.1, 120.0, 61, 1e-3, Options()),
        (0.1, 120.0, 62, 1e-3, Options()),
        (0.01, 60.0, 63, 1e-4, Options(delay="none")),
    ],
)
def test_noise_free_accuracy(T0, duration, seed, limit, options):
    """Issue #9, item 5: M, C mu and g of the paper robot to the issue's limits (1e-3 at 0.1 s,
    1e-4 at 0.01 s) from noise-free `ident` logs, with the defaults of `amgen identify` (Huber
    loss, lambda 5 rad/s; delay auto at 0.1 s; at 0.01 s `--delay none`, which the README
    recommends for logs of a plant known to have none: the delay search over 6000 samples takes
    minutes). Error: the max over 100 random states within the log's range of
    max|A_hat - A| / max|A| (model_errors above). Seeds not used in development (1, 5, 23, 24
    were). What is left after the reconstruction of mu between the samples with the model's
    one-sided derivatives (the cubic per period, q linear between samples): measured 3e-5 to
    2.3e-4 at 0.1 s and 3e-7 at 0.01 s (with straight lines between samples 3.5e-3 and 1.7e-4).
    With delay auto the delay must come out as none (a grid step would bias the lag terms)."""
    desc = load_description("paper")
    t, u = excitation(desc.n, duration, T0, "ident", seed=seed)
    log = record(desc, t, u, desc.defaults())
    result = identify(desc, log, options=options)
    errors = model_errors(desc, log, result.theta)
    assert max(errors.values()) <= limit, errors
    assert not np.any(result.delay), result.delay


def test_delay_is_recovered_and_none_is_found_without_one(flight):
    """A plant with whole and fractional input delays (amgen.runtime.delay): the estimate lands on
    the truth's delay grid point or a neighbour (T0 / 10 = 0.01 s), and on a plant without delay
    no channel gets more than two grid steps. Noise-free, but the lsq fit at each candidate is
    approximate at 0.1 s sampling (M to ~3e-3, the filter's reconstruction between samples) and a
    delay of a grid step or two absorbs that small lag error: measured 0.01 and 0.02 s at most."""
    truth = np.array([0.2, 0.15, 0.25, 0.1, 0.05, 0.03, 0.0])
    t, u = excitation(flight.n, 40.0, 0.1, "ident", seed=31)
    delayed = record(flight, t, u, flight.defaults(), delay=truth)
    found = identify(flight, delayed, options=Options(loss="linear")).delay
    assert np.max(np.abs(found - truth)) <= 0.02 + 1e-9, found
    plain = record(flight, t, u, flight.defaults())
    assert np.max(identify(flight, plain, options=Options(loss="linear")).delay) <= 0.02 + 1e-9


def test_plant_delay_of_whole_periods_is_a_shifted_command(flight):
    """A delay of 3 periods on every channel is the undelayed plant driven by the command shifted
    by 3 samples (the first command before the start): bit for bit."""
    t, u = excitation(flight.n, 10.0, 0.1, "ident", seed=4)
    delayed = record(flight, t, u, flight.defaults(), delay=[0.3] * flight.n)
    shifted = np.vstack([np.repeat(u[:1], 3, axis=0), u[:-3]])
    plain = record(flight, t, shifted, flight.defaults())
    assert np.array_equal(delayed.mu, plain.mu) and np.array_equal(delayed.q, plain.q)


def test_validation_model_applies_the_same_fractional_delay_as_the_plant(flight):
    """predict() with the plant's own parameters and delay reproduces a delayed plant's log (up to
    the arm configuration held over each period in validation: ~1e-4), and without the delay it
    does not."""
    delay = [0.23, 0.0, 0.17, 0.05, 0.0, 0.12, 0.0]
    t, u = excitation(flight.n, 20.0, 0.1, "steps", seed=6)
    log = record(flight, t, u, flight.defaults(), delay=delay)
    with_delay = predict(flight, flight.defaults(), log, delay=delay)
    without = predict(flight, flight.defaults(), log)
    assert np.min(fit_percent(log.mu, with_delay)) > 99.9
    assert np.min(fit_percent(log.mu, without)[[0, 2, 5]]) < 99.0


def test_bursts_of_outliers_are_removed_and_reported(flight):
    """Bursts of 3 samples of +-6 rad/s on q3_dot at 6 instants of an otherwise noise-free log
    (mu enters the regressor, so a robust loss on the residual alone cannot undo them): all six
    are found, reported, and row q3_dot is identified as from the clean log (within a factor 2
    plus 5e-3: the straight line across a burst is not the true signal, an absolute error of the
    18 replaced samples of 600 that does not shrink with the clean fit's; measured M 1.8e-3,
    C mu 6.9e-4, g 3.2e-3 against 5.3e-4, 1.9e-5, 1.0e-3 clean; before the reconstruction
    between samples 5.6e-2, 1.5e-3, 7.6e-2 against 5.7e-2, 1.5e-3, 5.8e-2)."""
    t, u = excitation(flight.n, 60.0, 0.1, "ident", seed=8)
    log = record(flight, t, u, flight.defaults())
    mu = log.mu.copy()
    for k, sign in zip(range(60, 600, 90), [1, -1, 1, -1, 1, -1]):
        mu[k : k + 3, 6] += 6.0 * sign
    bad = Log("bursts", log.t, log.q, mu, log.mu_ref)
    result = identify(flight, bad, options=Options(delay="none"))
    assert any(n.startswith("mu6: 6 spike(s) or burst(s)") for n in result.notes), result.notes
    robust = Options(delay="none")
    clean = model_errors(flight, log, identify(flight, log, options=robust).theta, row=6)
    errors = model_errors(flight, bad, result.theta, row=6)
    assert all(errors[k] < 2 * clean[k] + 5e-3 for k in errors), (clean, errors)


# ---------------------------------------------------------------------------------------------
# Methods


def test_physical_method_reproduces_itself_in_the_plant(tmp_path, flight):
    """--method physical: [parameters] reproduce [theta] exactly, so the simulated plant with that
    file (amgen excite --params, its delay included) is the identified model: validation of the
    file on that log is perfect up to the arm configuration held in validation."""
    t, u = excitation(flight.n, 40.0, 0.1, "ident", seed=9)
    log_path = tmp_path / "ident.csv"
    write_log(
        record(flight, t, u, flight.defaults(), noise=True, seed=9, delay=PLATFORM_DELAY), log_path
    )
    params = tmp_path / "p.toml"
    result = subprocess.run(
        CLI + ["identify", str(log_path), *ROBOT, "--method", "physical", "--out", str(params)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    mismatch = float(result.stdout.split("reproduce theta to ")[1].split()[0])
    assert mismatch < 1e-9
    sim_log = tmp_path / "replay.csv"
    subprocess.run(
        CLI
        + [
            "excite",
            *ROBOT,
            "--kind",
            "steps",
            "--duration",
            "20",
            "--params",
            str(params),
            "--seed",
            "3",
            "--out",
            str(sim_log),
        ],
        check=True,
        capture_output=True,
    )
    val = subprocess.run(
        CLI + ["validate", str(params), str(sim_log), *ROBOT, "--out", str(tmp_path / "v")],
        capture_output=True,
        text=True,
    )
    assert val.returncode == 0, val.stderr
    fits = json.loads((tmp_path / "v" / "validation.json").read_text())["model_fit_percent"]
    assert min(fits) > 99.9, fits


def test_output_error_improves_the_simulation_of_a_perturbed_start(flight):
    """Output error from a start 10 % off on every platform parameter (noise-free log): the
    refinement brings the simulation fit of a held-out log back near 100 %."""
    from amgen.identification import fit
    from amgen.identification.output_error import refine

    t, u = excitation(flight.n, 25.0, 0.1, "ident", seed=12)
    log = record(flight, t, u, flight.defaults())
    problem = fit._Problem(flight, log, None, NO_DELAY)
    truth = problem.theta0.copy()
    start = truth * np.where(np.array(problem.rows) < 4, 1.1, 1.0)
    identified = np.ones(len(truth), bool)
    refined, _ = refine(problem, start, identified, np.zeros(flight.n))
    held_out = record(flight, *excitation(flight.n, 20.0, 0.1, "steps", seed=13), flight.defaults())
    before = fit_percent(held_out.mu, predict(flight, flight.defaults(), held_out, start))
    after = fit_percent(held_out.mu, predict(flight, flight.defaults(), held_out, refined))
    assert np.mean(after) > 99.5 and np.mean(after) > np.mean(before) + 0.5, (before, after)


# ---------------------------------------------------------------------------------------------
# Validation on several logs, the delay in the closed loop


@pytest.fixture(scope="module")
def two_logs(tmp_path_factory, flight):
    tmp = tmp_path_factory.mktemp("logs")
    paths = []
    for kind, seed in (("ident", 1), ("steps", 2), ("smooth", 3)):
        t, u = excitation(flight.n, 30.0, 0.1, kind, seed=seed)
        path = tmp / f"{kind}.csv"
        delay = [2 * d for d in PLATFORM_DELAY]
        write_log(record(flight, t, u, flight.defaults(), noise=True, seed=seed, delay=delay), path)
        paths.append(path)
    params = tmp / "p.toml"
    subprocess.run(
        CLI + ["identify", str(paths[0]), *ROBOT, "--out", str(params)],
        check=True,
        capture_output=True,
    )
    return params, paths[1:]


def test_validate_several_logs(tmp_path, two_logs):
    params, logs = two_logs
    out = tmp_path / "v"
    result = subprocess.run(
        CLI + ["validate", str(params), *map(str, logs), *ROBOT, "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "validation.json").read_text())
    assert len(report["logs"]) == 2 and "mean over 2 logs" in result.stdout
    for c in range(7):
        first, second = (r["model_fit_percent"][c] for r in report["logs"])
        mean = (first + second) / 2
        assert math.isclose(report["model_fit_percent"][c], mean, rel_tol=1e-12)
    assert (out / "validation.png").is_file() and (out / "validation_2.png").is_file()
    single = subprocess.run(
        CLI + ["validate", str(params), str(logs[0]), *ROBOT, "--out", str(tmp_path / "s")],
        capture_output=True,
        text=True,
    )
    one = json.loads((tmp_path / "s" / "validation.json").read_text())
    assert {"model_fit_percent", "baseline_fit_percent", "channels", "log"} <= set(one)
    assert one["model_fit_percent"] == report["logs"][0]["model_fit_percent"]
    assert single.returncode == 0


def test_validate_bad_second_log_writes_nothing(tmp_path, two_logs):
    params, logs = two_logs
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q0\n0,1\n")
    out = tmp_path / "v"
    result = subprocess.run(
        CLI
        + [
            "validate",
            str(params),
            str(logs[0]),
            str(bad),
            "--robot",
            "hexacopter-flight",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "missing columns" in result.stderr and not out.exists()


def test_bad_delay_in_parameter_file_exit_2(tmp_path, two_logs):
    params, _ = two_logs
    text = params.read_text()
    start = text.index("delay = [")
    broken = tmp_path / "p.toml"
    end = text.index("]", start) + 1
    broken.write_text(text[:start] + "delay = [0.1, -1, 0, 0, 0, 0, 0]" + text[end:])
    result = subprocess.run(
        CLI
        + [
            "simulate",
            "paper-position-2",
            *ROBOT,
            "--backend",
            "python",
            "--params",
            str(broken),
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "model.delay" in result.stderr
    assert not (tmp_path / "r").exists()


def test_simulate_delay_compensation_option(tmp_path, two_logs):
    """The command line: --delay-compensation predict with an identified delay is recorded in
    the summary; an unknown value is one error line, exit 2, nothing written."""
    params, _ = two_logs
    base = CLI + ["simulate", "paper-position-2", *ROBOT, "--backend", "c", "--params", str(params)]
    bad = subprocess.run(
        base + ["--delay-compensation", "smith", "--out", str(tmp_path / "bad")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.startswith("amgen: error: --delay-compensation")
    assert not (tmp_path / "bad").exists()
    good = subprocess.run(
        base + ["--delay-compensation", "predict", "--out", str(tmp_path / "good")],
        capture_output=True,
        text=True,
    )
    assert good.returncode == 0, good.stderr
    settings = json.loads((tmp_path / "good" / "summary.json").read_text())["settings"]
    assert settings["delay_compensation"] == "predict" and max(settings["plant_delay"]) > 0


def test_closed_loop_with_a_delayed_plant(flight):
    """simulate --params applies the delay to the plant only (the controller ignores it): both
    backends stay bit-identical and the run differs from the undelayed one. Measured behaviour,
    documented in the README: with the compensation on, its velocity-error feedback (eq. 78)
    acting on a plant with 0.2 s of dead time no longer settles (0.26 m final error against 5e-10
    without the delay); without compensation the settled error is the hover offset's (0.114 m)
    with or without the delay (the steady state does not depend on a dead time)."""
    scenario = load_scenario("paper-position-2", flight.n)
    delay = [0.2, 0.2, 0.2, 0.2, 0.0, 0.0, 0.0]
    runs = {b: simulate(scenario, flight, b, "on", delay=delay) for b in ("python", "c")}
    assert np.array_equal(runs["python"].log, runs["c"].log)
    plain = simulate(scenario, flight, "c", "on")
    assert not np.array_equal(plain.log, runs["c"].log)
    assert runs["c"].summary["settings"]["plant_delay"] == pytest.approx(delay)
    assert plain.summary["final_position_error"] < 1e-6
    assert runs["c"].summary["final_position_error"] > 0.05
    off = [
        simulate(scenario, flight, "c", "off", delay=d).summary["final_position_error"]
        for d in (None, delay)
    ]
    assert abs(off[0] - off[1]) < 1e-3 and off[0] > 0.05, off


@pytest.mark.parametrize("dead_time", [0.1, 0.3])
def test_delay_compensation_ignore_or_predict(flight, dead_time):
    """Issue #9, item 4: both options for the controller on a plant with a dead time of 0.1 /
    0.3 s on the platform channels (paper-position-2, compensation on, the exact model). Ignored,
    the compensation's velocity-error feedback acts on stale data and the loop oscillates around
    the target: over the last 10 s the position error stays above 0.04 m (measured 0.048-0.092 m
    at 0.1 s, 0.44-0.49 m at 0.3 s). Predicted (the controller acts on the state its model
    reaches over the dead time with the commands still in the delay line), the loop settles as
    without delay: below 1e-6 m over the last 10 s (measured 4e-10 to 1.2e-9: the model is exact,
    so the prediction is too; the limit leaves room for the RK4 rounding of the two runs)."""
    scenario = load_scenario("paper-position-2", flight.n)
    delay = [dead_time] * 4 + [0.0] * 3
    last = int(round(10.0 / scenario.T0))
    errors = {}
    for option in ("ignore", "predict"):
        run = simulate(scenario, flight, "c", "on", delay=delay, delay_compensation=option)
        assert run.summary["settings"]["delay_compensation"] == option
        error = np.linalg.norm(run.log[:, -8:-5] - run.log[:, -4:-1], axis=1)[-last:]
        errors[option] = (float(error.min()), float(error.max()))
    assert errors["ignore"][0] > 0.04, errors
    assert errors["predict"][1] < 1e-6, errors


def test_delay_prediction_is_the_same_in_both_backends(flight):
    """The predictor steps the controller's model with the generated plant step of each backend,
    bit-identical like the rest of the loop (20 s of paper-position-2); an unknown option is
    refused."""
    scenario = dataclasses.replace(load_scenario("paper-position-2", flight.n), duration=20.0)
    delay = [0.2, 0.2, 0.2, 0.2, 0.0, 0.0, 0.0]
    runs = [
        simulate(scenario, flight, b, "on", delay=delay, delay_compensation="predict")
        for b in ("python", "c")
    ]
    assert np.array_equal(runs[0].log, runs[1].log)
    ignored = simulate(scenario, flight, "c", "on", delay=delay)
    assert not np.array_equal(ignored.log, runs[1].log)
    with pytest.raises(AmgenInputError, match="delay-compensation"):
        simulate(scenario, flight, "c", "on", delay=delay, delay_compensation="smith")


# ---------------------------------------------------------------------------------------------
# The real flight: both cross-validation directions


@pytest.mark.parametrize(
    "ident,val",
    [(["--fraction", "0.7"], ["--start", "0.7"]), (["--start", "0.3"], ["--stop", "0.3"])],
)
def test_real_flight_beats_the_baseline_both_ways(tmp_path, ident, val):
    """The issue's check on the flight we have: fit on 70 %, validate on the other 30 %, each way;
    the mean over the channels above the first-order baseline (fitted on the same 70 %)."""
    require(REAL_LOG.is_file(), f"the real flight log {REAL_LOG} (shared/data)")
    params = tmp_path / "p.toml"
    result = subprocess.run(
        CLI + ["identify", str(REAL_LOG), *ROBOT, *ident, "--out", str(params)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "first sample dropped" in result.stdout and "input delay" in result.stdout
    out = tmp_path / "v"
    result = subprocess.run(
        CLI + ["validate", str(params), str(REAL_LOG), *ROBOT, *val, "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "validation.json").read_text())
    assert report["model_mean_fit_percent"] > report["baseline_mean_fit_percent"] + 5, report
    assert read_log(REAL_LOG, 7).t[0] == 0.0  # the file is read, never changed
