"""Identification (issue #4): regressor, accuracy on simulated logs, methods, bad logs, real
data."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require

from amgen import resources
from amgen.control.scenario import load_scenario
from amgen.control.simulate import simulate
from amgen.identification.excitation import excitation, record
from amgen.identification.fit import (
    Options,
    identify,
    model_from_theta,
    physical_parameters,
    reject_spikes,
)
from amgen.identification.reconstruction import filter_cascade, hermite_nodes, secant_slopes
from amgen.logs import Log, write_log
from amgen.model.description import load_description
from amgen.runtime import loader

CLI = [sys.executable, "-m", "amgen.cli"]
PAPER = Options(delay="none", loss="linear")  # the paper's model structure and cost
REAL_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "flight_ident_1.csv"


@pytest.fixture(scope="module")
def paper():
    desc = load_description("paper")
    module = loader.python_module(desc)
    return desc, module, module.prepare(desc.defaults())


def model_errors(module, pp, theta, states=100):
    """max over random states of max|A_hat - A| / max|A| for A = M, C mu, g."""
    rng = np.random.default_rng(0)
    worst = {"M": 0.0, "C_mu": 0.0, "g": 0.0}
    for _ in range(states):
        q, mu = rng.uniform(-3, 3, 7), rng.uniform(-1, 1, 7)
        identified = model_from_theta(module, pp, q, mu, theta)
        true = module.mass_matrix(q, pp), module.coriolis_mu(q, mu, pp), module.gravity(q, pp)
        for key, a, b in zip(worst, identified, true):
            worst[key] = max(worst[key], float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    return worst


@pytest.mark.parametrize("name", ["paper", "arm4dof", "hexacopter-flight"])
def test_base_parameters_are_a_basis(name):
    """Every row's regressor columns are linearly independent (numerical rank at random states), so
    no base parameter is redundant, and every row of eq. 49 has parameters of its own."""
    desc = load_description(name)
    module = loader.python_module(desc)
    pp = module.prepare()
    rng = np.random.default_rng(0)
    n = desc.n
    samples = np.array(
        [
            module.regressor(
                rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), pp
            )
            for _ in range(400)
        ]
    )
    rows = np.array(module.THETA_ROWS)
    assert sorted(set(rows)) == list(range(n))
    for i in range(n):
        block = samples[:, i, rows == i]
        assert np.linalg.matrix_rank(block / np.linalg.norm(block, axis=0)) == block.shape[1]
        assert np.all(samples[:, i, rows != i] == 0)  # block-sparse: row i sees only its own theta


@pytest.fixture(scope="module")
def clean_logs(paper):
    desc = paper[0]
    logs = {}
    for T0 in (0.1, 0.01):
        t, u = excitation(desc.n, 120.0, T0, "ident", seed=1)
        logs[T0] = record(desc, t, u, desc.defaults())
    return logs


def test_lsq_recovers_the_model_and_improves_with_finer_sampling(paper, clean_logs):
    """Noise-free: the filter's discretisation and its commutation with the slowly varying
    regressor are the only errors, both shrinking with the sampling period (and lambda = 0.5 /
    T)."""
    desc, module, pp = paper
    coarse = model_errors(module, pp, identify(desc, clean_logs[0.1], options=PAPER).theta)
    fine = model_errors(module, pp, identify(desc, clean_logs[0.01], options=PAPER).theta)
    assert all(fine[k] < coarse[k] for k in fine), (coarse, fine)
    assert max(fine.values()) < 1e-3, fine
    assert max(coarse.values()) < 2e-2, coarse


def test_quasi_newton_reaches_the_lsq_optimum_from_a_perturbed_start(paper, clean_logs):
    desc = paper[0]
    lsq = identify(desc, clean_logs[0.1], options=PAPER)
    start = lsq.theta * (1 + 0.3 * np.random.default_rng(4).standard_normal(len(lsq.theta)))
    qn = identify(desc, clean_logs[0.1], "quasi-newton", start=start, options=PAPER)
    effect = np.abs(qn.theta - lsq.theta) * lsq.column_rms  # in mu_ref units
    assert np.max(effect) < 1e-6
    assert np.mean(list(qn.residual.values())) <= np.mean(list(lsq.residual.values())) * (1 + 1e-6)


def test_noise_gives_a_bounded_error(paper):
    """Sensor noise (5 cm/s, 0.05 rad/s, quantised joint rates) over 300 s at 0.1 s with lambda = 2
    rad/s: the noise in the filtered acceleration (~lambda sigma / sqrt(2)) biases the inertia terms
    by a few percent (errors in variables); g, two orders below the commands (the autopilot's hover
    offset), is judged in absolute terms against the 1 m/s scale of the commands."""
    desc, module, pp = paper
    t, u = excitation(desc.n, 300.0, 0.1, "ident", seed=1)
    log = record(desc, t, u, desc.defaults(), noise=True, seed=1)
    theta = identify(desc, log, lam=2.0, options=PAPER).theta
    errors = model_errors(module, pp, theta)
    assert errors["M"] < 0.05 and errors["C_mu"] < 0.1, errors
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-3, 3, 7)
        g_hat = model_from_theta(module, pp, q, np.zeros(7), theta)[2]
        assert np.max(np.abs(g_hat - module.gravity(q, pp))) < 0.01


def test_identified_model_compensates_like_the_true_one(paper, clean_logs):
    desc = paper[0]
    values, mismatch = physical_parameters(desc, identify(desc, clean_logs[0.1], options=PAPER))
    assert mismatch < 1e-3
    scenario = load_scenario("paper-trajectory")
    true = simulate(scenario, desc, "c", "on").summary["rmse_position"]
    with_identified = simulate(scenario, desc, "c", "on", controller=values).summary[
        "rmse_position"
    ]
    assert abs(with_identified - true) < 0.02 * true


def test_filter_is_exact_for_a_ramp():
    """The cascade of lam / (s + lam) over the reconstruction's nodes, against the closed-form
    responses to 2 t from rest (exact for any polynomial of degree <= NODES per period; a ramp's
    closed form is independent of the code; 1e-12: rounding over 200 periods)."""
    t = np.cumsum(np.r_[0, np.random.default_rng(0).uniform(0.05, 0.15, 200)])  # irregular sampling
    lam = 3.0
    x = hermite_nodes(t, (2 * t)[:, None], *secant_slopes(t, (2 * t)[:, None]))
    y1, y2 = filter_cascade(t, x, lam)
    e = np.exp(-lam * t)
    first = 2 * t - 2 / lam * (1 - e)  # lam/(s + lam) applied to 2 t
    second = 2 * t - 4 / lam + (4 / lam + 2 * t) * e  # (lam/(s + lam))^2 applied to 2 t
    assert np.max(np.abs(y1[:, 0] - first)) < 1e-12
    assert np.max(np.abs(y2[:, 0] - second)) < 1e-12


def test_a_three_sample_burst_is_removed_but_a_longer_pulse_kept():
    x = np.r_[np.zeros(20), np.ones(20) * 1.5]
    x[5:8] = 7.0
    x[25:29] = -6.0  # four samples: a pulse, not an outlier burst
    cleaned, count = reject_spikes(x)
    assert count == 1 and np.array_equal(cleaned[5:8], np.zeros(3))
    assert np.array_equal(cleaned[20:], x[20:])


def test_spikes_are_removed_but_steps_are_kept():
    x = np.r_[np.zeros(20), np.ones(20) * 1.5, np.ones(20) * -0.5]
    x[30] = 8.7
    cleaned, count = reject_spikes(x)
    assert count == 1 and cleaned[30] == 1.5
    assert np.array_equal(np.delete(cleaned, 30), np.delete(x, 30))


def _write(tmp_path, log, name="log.csv"):
    path = tmp_path / name
    write_log(log, path)
    return path


@pytest.mark.parametrize(
    "edit,phrase",
    [
        (
            lambda lines: (
                [lines[0].replace(",mu_ref6", "")] + [line.rsplit(",", 1)[0] for line in lines[1:]]
            ),
            "missing columns mu_ref6",
        ),
        (
            lambda lines: (
                lines[:5] + [lines[5].replace(lines[5].split(",")[3], "nan", 1)] + lines[6:]
            ),
            "not finite",
        ),
        (lambda lines: lines[:5] + [lines[6], lines[5]] + lines[7:], "time does not increase"),
        (lambda lines: lines[:20], "identification needs at least"),
        (
            lambda lines: (
                lines[:5] + [lines[5].replace(lines[5].split(",")[3], "abc", 1)] + lines[6:]
            ),
            "not a number",
        ),
    ],
)
def test_bad_logs_exit_2(tmp_path, paper, clean_logs, edit, phrase):
    path = _write(tmp_path, clean_logs[0.1])
    path.write_text("\n".join(edit(path.read_text().splitlines())) + "\n")
    result = subprocess.run(
        CLI + ["identify", str(path), "--out", str(tmp_path / "p.toml")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2, result.stderr
    assert phrase in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "p.toml").exists()


def test_rank_deficient_excitation_exit_2(tmp_path, paper):
    desc = paper[0]
    t, u = excitation(desc.n, 60.0, 0.1, "ident", seed=2)
    u[:, 4:] = 0.0  # the arm never moves: its inertial parameters cannot be seen
    path = _write(tmp_path, record(desc, t, u, desc.defaults()))
    result = subprocess.run(
        CLI + ["identify", str(path), "--out", str(tmp_path / "p.toml")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "rank-deficient excitation" in result.stderr, result.stderr


def test_parameter_file_feeds_simulate_eval_and_c(tmp_path, paper, clean_logs):
    path = _write(tmp_path, clean_logs[0.1])
    params = tmp_path / "p.toml"
    subprocess.run(
        CLI + ["identify", str(path), "--out", str(params)], check=True, capture_output=True
    )
    sim = subprocess.run(
        CLI
        + [
            "simulate",
            "paper-position-2",
            "--backend",
            "c",
            "--params",
            str(params),
            "--out",
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
    )
    assert sim.returncode == 0, sim.stderr
    request = '{"states": [{"q": [0, 0, 0, 0, 0.1, 0.2, 0.3], "mu": [0, 0, 0, 0, 0, 0, 0]}]}'
    ev = subprocess.run(
        CLI + ["eval", "--backend", "python", "--params", str(params), "--input", "-"],
        input=request,
        capture_output=True,
        text=True,
    )
    assert ev.returncode == 0, ev.stderr
    import json

    result = json.loads(ev.stdout)["results"][0]
    assert {"M", "C", "g"} <= set(result) and "Mbar" not in result and "left out" in ev.stderr
    source = tmp_path / "init.c"
    source.write_text(
        f'#include "am_paper.h"\n#include "{params.with_suffix(".h")}"\n'
        "int main(void) { am_paper_params p = AM_PAPER_IDENTIFIED_PARAMS; am_paper_prepared pp;\n"
        "  return am_paper_prepare(&p, &pp); }\n"
    )
    generated = resources.generated() / "c"
    compiled = subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-Wall",
            "-Werror",
            f"-I{generated}",
            f"-I{resources.c_runtime()}",
            str(source),
            str(generated / "am_paper.c"),
            "-lm",
            "-o",
            str(tmp_path / "init"),
        ],
        capture_output=True,
        text=True,
    )
    assert compiled.returncode == 0, compiled.stderr
    assert subprocess.run([str(tmp_path / "init")]).returncode == 0  # AM_OK: a valid parameter set


def test_real_flight_identifies_and_validates(tmp_path):
    require(REAL_LOG.is_file(), f"the real flight log {REAL_LOG} (shared/data)")
    params = tmp_path / "real.toml"
    result = subprocess.run(
        CLI
        + [
            "identify",
            str(REAL_LOG),
            "--robot",
            "hexacopter-flight",
            "--fraction",
            "0.7",
            "--out",
            str(params),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "q2 is constant" in result.stdout and "spike" in result.stdout
    val = subprocess.run(
        CLI
        + [
            "validate",
            str(params),
            str(REAL_LOG),
            "--robot",
            "hexacopter-flight",
            "--start",
            "0.7",
            "--out",
            str(tmp_path / "v"),
        ],
        capture_output=True,
        text=True,
    )
    assert val.returncode == 0, val.stderr
    import json

    fits = json.loads((tmp_path / "v" / "validation.json").read_text())["model_fit_percent"]
    assert min(fits[4:]) > 80  # the servos are well modelled on held-out data
    assert min(fits[:4]) > 30  # the platform channels, with their unmodelled lag, less so


def test_irregular_sampling_uses_the_real_time_stamps(paper):
    """Control periods drawn between 5 and 15 ms (a jittery logger): the exact filter between the
    real time stamps fits as well as on a regular 10 ms log (within a factor 2 plus 1e-3)."""
    from amgen.runtime.loader import CControl, CModel

    desc, module, pp = paper
    t = np.r_[0, np.cumsum(np.random.default_rng(3).uniform(0.005, 0.015, 11999))]
    _, u_regular = excitation(desc.n, 120.0, 0.01, "ident", seed=1)
    u = u_regular[np.minimum(np.round(t / 0.01).astype(int), len(u_regular) - 1)]
    plant, plant_pp = CControl(desc), CModel(desc).prepare(desc.defaults())
    q, mu = np.zeros(7), np.zeros(7)
    qs, mus = [q.copy()], [mu.copy()]
    for k in range(len(t) - 1):
        q, mu = plant.plant_step(plant_pp, u[k], np.zeros(7), t[k + 1] - t[k], 10, q, mu)
        qs.append(q.copy())
        mus.append(mu.copy())
    irregular = Log("irregular", t, np.array(qs), np.array(mus), u)
    regular_log = record(desc, *excitation(desc.n, 120.0, 0.01, "ident", seed=1), desc.defaults())
    regular = model_errors(module, pp, identify(desc, regular_log, options=PAPER).theta)
    errors = model_errors(module, pp, identify(desc, irregular, options=PAPER).theta)
    assert max(errors.values()) < 2 * max(regular.values()) + 1e-3, (regular, errors)
