"""amgen montecarlo (issue 13): --vary validation, determinism whatever the workers or the
scheduler (a real `dask scheduler` / `dask worker` pair on 127.0.0.1), outputs, progress bar only
on a terminal, and the eq. 89 check.

Studies here are small (a dozen runs of paper-trajectory shortened to a few seconds): what is
tested is the plumbing and the arithmetic, not the statistics. Rows are compared *exactly*: every
run is the same C and numpy arithmetic on the same inputs whatever process computes it.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import on_a_terminal

from amgen.cli import main
from amgen.control import montecarlo as mc

BIN = Path(sys.executable).parent
AMGEN = str(BIN / "amgen")
DASK = str(BIN / "dask")
STUDY = [
    "paper-trajectory",
    "--runs",
    "10",
    "--duration",
    "6",
    "--seed",
    "7",
    "--compensation",
    "on,current,off",
]


def amgen(*args, **kwargs):
    return subprocess.run([AMGEN, *args], capture_output=True, text=True, timeout=600, **kwargs)


def rows(out: Path):
    return pq.read_table(out / "runs.parquet").to_pylist()


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "local2"
    result = amgen("montecarlo", *STUDY, "--workers", "2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    return out, result


# --------------------------------------------------------------------------------------------
# --vary files


BAD_VARY = [
    ("[mismatch]\nm9 = { relative = 0.1 }\n", "mismatch.m9", "unknown parameter"),
    ("[mismatch]\nm3 = { relative = 1.5 }\n", "mismatch.m3.relative", "must be in [0, 1)"),
    (
        "[mismatch]\nm3 = { relative = 0.1, distribution = 'cauchy' }\n",
        "mismatch.m3.distribution",
        "uniform or normal",
    ),
    ("[wind]\nspeed = { uniform = [0.3, 0.1] }\n", "wind.speed.uniform", "above upper bound"),
    ("[wind]\nspeed = { normal = [0.1, 0.1] }\n", "wind.speed", "must not be negative"),
    ("[wind]\ngusts = 0.1\n", "wind.gusts", "unknown key"),
    ("[noise]\nscale = 'loud'\n", "noise.scale", "must be a number"),
    ("[noise]\nq = [0.1, 0.1]\n", "noise.q", "list of 7"),
    ("[initial]\nq = [0, 0, 0]\n", "initial.q", "list of 7"),
    ("[initial]\nmu = { uniform = [0, nan] }\n", "initial.mu.uniform", "finite"),
    ("[initial]\nq = 0.1\nyaw = 0.1\n", "initial.yaw", "not both"),
    ("[initial]\njoints = [0.1]\n", "initial.joints", "must be a number"),
    ("[weather]\nrain = 1\n", "weather", "unknown key"),
    ("[wind\n", "", "not valid TOML"),
]


@pytest.mark.parametrize("text, key, problem", BAD_VARY, ids=[k or "toml" for _, k, _ in BAD_VARY])
def test_bad_vary_exits_2_naming_file_and_key(tmp_path, capsys, text, key, problem):
    vary = tmp_path / "vary.toml"
    vary.write_text(text)
    out = tmp_path / "out"
    status = main(
        ["montecarlo", "paper-trajectory", "--runs", "2", "--vary", str(vary), "--out", str(out)]
    )
    assert status == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"amgen: error: {vary}: {key}" if key else f"amgen: error: {vary}: ")
    assert problem in line and "\n" not in line
    assert not out.exists()


def test_bundled_vary_covers_the_realistic_setting():
    """The realistic setting's plant/controller ratios lie inside the bundled ranges."""
    from amgen.model.description import load_description
    from amgen.model.hardware import sensor_noise

    vary = mc.vary_mod.load_vary(mc.vary_mod.bundled_vary(), load_description("paper"))
    for name, ratio in (("m_u", 1 / 1.15), ("I_u", 1 / 0.8), ("Gd", 1 / 1.2), ("Gb", 1 / 0.9)):
        _, r = vary["mismatch"][name]
        assert 1 - r <= ratio <= 1 + r, name
    _, lo, hi = vary["wind"]["speed"]
    assert lo <= np.hypot(0.15, -0.1) <= hi
    assert vary["wind"]["gust_horizontal"][2] >= 0.1 and vary["wind"]["gust_vertical"][2] >= 0.04
    assert vary["noise"]["base_q"] == sensor_noise(7)[0]
    assert vary["noise"]["scale"][1] <= 1 <= vary["noise"]["scale"][2]


PAPER_NAMES = """m_u = { relative = 0.15 }
m1 = { relative = 0.15 }
m2 = { relative = 0.15 }
m3 = { relative = 0.15 }
I_u = { relative = 0.25 }
I1 = { relative = 0.25 }
I2 = { relative = 0.25 }
I3 = { relative = 0.25 }
"""
PAPER_INITIAL = """q = [
    { uniform = [-0.5, 0.5] }, { uniform = [-0.5, 0.5] }, { uniform = [-0.5, 0.5] },
    { uniform = [-0.2, 0.2] }, { uniform = [-0.1, 0.1] }, { uniform = [-0.1, 0.1] },
    { uniform = [-0.1, 0.1] },
]
"""


def test_classes_of_the_bundled_vary_are_the_paper_robots_names_and_fit_every_robot(tmp_path):
    """``masses``, ``inertias`` and ``position``, ``yaw``, ``joints`` (the bundled default since
    its paper-only names made it refuse every other robot): for the paper robot the file means
    what it meant with the names (the file before, rebuilt here), so its draws are unchanged;
    for every bundled robot every mass and inertia parameter is drawn, and a body's tensor
    entries share one factor (they stay positive semi-definite)."""
    from amgen.model.description import load_description
    from amgen.resources import robots

    bundled = mc.vary_mod.bundled_vary().read_text()
    classes = "masses = { relative = 0.15 }\ninertias = { relative = 0.25 }\n"
    initial = (
        "position = { uniform = [-0.5, 0.5] }\nyaw = { uniform = [-0.2, 0.2] }\n"
        "joints = { uniform = [-0.1, 0.1] }\n"
    )
    assert classes in bundled and bundled.endswith(initial)
    before = tmp_path / "before.toml"
    before.write_text(bundled.replace(classes, PAPER_NAMES).replace(initial, PAPER_INITIAL))
    paper = load_description("paper")
    old, new = (mc.vary_mod.load_vary(f, paper) for f in (before, mc.vary_mod.bundled_vary()))
    assert {**old, "path": ""} == {**new, "path": ""} and new["tied"] == {}
    rng = np.random.default_rng(0)
    for path in sorted(robots().glob("*.toml")):
        desc = load_description(path)
        vary = mc.vary_mod.load_vary(mc.vary_mod.bundled_vary(), desc)
        drawn = set(vary["mismatch"]) | set(vary["tied"])
        assert set(desc.mass_parameters()) | set(desc.inertia_parameters()) <= drawn, path.stem
        assert len(vary["initial"]["q"]) == desc.n
        nominal = mc.vary_mod.resolve_parameters(desc, None)
        factors = mc.vary_mod.sample(vary, rng, nominal, desc.n)["factors"]
        for _, body in desc.bodies():
            entries = {f for t in body.inertia for f in t.factors}
            assert len({factors[f] for f in entries}) <= 1, (path.stem, entries)
    borinot = load_description("borinot")
    assert mc.vary_mod.load_vary(mc.vary_mod.bundled_vary(), borinot)["tied"]["I1_yz"] == "I1_xx"


def test_a_parameter_named_on_its_own_keeps_its_entry_over_its_class(tmp_path):
    from amgen.model.description import load_description

    path = tmp_path / "v.toml"
    path.write_text("[mismatch]\nmasses = { relative = 0.1 }\nm2 = { relative = 0.5 }\n")
    vary = mc.vary_mod.load_vary(path, load_description("paper"))
    assert vary["mismatch"] == {
        "m_u": ("uniform", 0.1),
        "m1": ("uniform", 0.1),
        "m2": ("uniform", 0.5),
        "m3": ("uniform", 0.1),
    }


def test_bad_options_exit_2(tmp_path, capsys):
    for args in (
        ["--runs", "0"],
        ["--runs", "2", "--workers", "0"],
        ["--runs", "2", "--compensation", "maybe"],
        ["--runs", "2", "--duration", "1000"],
    ):
        assert main(["montecarlo", "paper-trajectory", *args, "--out", str(tmp_path / "o")]) == 2
        assert capsys.readouterr().err.startswith("amgen: error: "), args
        assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------------
# Determinism: the row of a run depends on its index only


def test_rows_do_not_depend_on_batching():
    spec = mc.make_spec("paper-trajectory", None, None, 7, ("on", "current"), 3.0)
    batch = mc.run_batch(spec, 2, 5)["rows"]
    single = [mc.simulate_run(spec, r)[0] for r in (4, 3, 2)][::-1]
    assert batch == single
    assert [r["run"] for r in batch] == [2, 3, 4]
    assert batch[0]["factor_m3"] != batch[1]["factor_m3"]  # independent draws per run


@pytest.mark.parametrize("group", [1, 4])
@pytest.mark.parametrize("runs, workers", [(10000, 2), (1000, 1), (37, 4), (1, 2), (402, 2)])
def test_batches_cover_every_run_once_and_shrink_at_the_end(runs, workers, group):
    bounds = mc.batches(runs, workers, group)
    assert bounds[0][0] == 0 and bounds[-1][1] == runs
    assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:]))  # contiguous, in run order
    sizes = [b - a for a, b in bounds]
    assert min(sizes) >= 1 and max(sizes) == sizes[0] <= 50
    assert sizes == sorted(sizes, reverse=True)
    assert all(n % group == 0 for n in sizes[:-1])  # whole groups of lanes but the last task
    assert sizes[-1] == min(group, runs) or sizes[-1] == runs % group  # the workers finish together


def test_study_outputs_and_no_progress_on_a_pipe(local_study):
    out, result = local_study
    assert result.stderr == ""  # not a terminal: no progress bar, nothing else
    assert "10 runs in" in result.stdout
    table = rows(out)
    assert [r["run"] for r in table] == list(range(10))
    for column in (
        "factor_m_u",
        "wind_x",
        "noise_scale",
        "q0_offset0",
        "on_rmse_position",
        "off_rmse_orientation",
        "current_final_position_error",
        "on_sup_error",
        "on_bound",
        "current_bound_holds",
        "on_saturated_instants",
    ):
        assert column in table[0], column
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 10 and set(summary["variants"]) == {"on", "current", "off"}
    assert summary["execution"]["client_cpu_seconds"] > 0
    q = summary["variants"]["on"]["quantiles"]["rmse_position"]
    assert q["q00"] <= q["q50"] <= q["q100"]
    assert "bound_check" not in summary["variants"]["off"]
    for name in ("rmse_histogram.png", "bound_check.png", "report.md"):
        assert (out / name).stat().st_size > 0
    worst = sorted(p.name for p in (out / "worst").iterdir())
    assert len(worst) == 3 * 3  # the 3 worst runs, each variant
    assert "eq. 89" in (out / "report.md").read_text()


def test_same_rows_with_one_worker(local_study, tmp_path):
    out, _ = local_study
    result = amgen("montecarlo", *STUDY, "--workers", "1", "--quiet", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert rows(tmp_path) == rows(out)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_same_rows_on_an_external_dask_cluster(local_study, tmp_path):
    """`dask scheduler` and `dask worker` as separate processes, as a user would start them."""
    out, _ = local_study
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [
            DASK,
            "worker",
            address,
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--host",
            "127.0.0.1",
            "--no-dashboard",
            "--local-directory",
            str(tmp_path / "worker"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        from dask.distributed import Client

        deadline = time.monotonic() + 120
        while True:
            try:
                with Client(address, timeout="5s") as client:
                    client.wait_for_workers(1, timeout=120)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        result = amgen(
            "montecarlo", *STUDY, "--scheduler", address, "--out", str(tmp_path / "cluster")
        )
        assert result.returncode == 0, result.stderr
        assert rows(tmp_path / "cluster") == rows(out)
        summary = json.loads((tmp_path / "cluster" / "summary.json").read_text())
        assert summary["execution"]["scheduler"] == address
    finally:
        for p in (worker, scheduler):
            p.terminate()
        for p in (worker, scheduler):
            p.wait(30)


# --------------------------------------------------------------------------------------------
# Progress on a terminal


def test_progress_bar_on_a_terminal_and_quiet(tmp_path):
    args = [
        "montecarlo",
        "paper-trajectory",
        "--runs",
        "3",
        "--duration",
        "2",
        "--compensation",
        "on",
        "--workers",
        "1",
    ]
    shown = on_a_terminal([AMGEN, *args, "--out", str(tmp_path / "a")])
    assert "montecarlo" in shown and "3/3" in shown
    assert "run/s" in shown or "s/run" in shown  # tqdm writes the rate either way
    assert on_a_terminal([AMGEN, *args, "--quiet", "--out", str(tmp_path / "b")]) == ""


# --------------------------------------------------------------------------------------------
# The bound


def test_vector_mass_matrix_is_the_generated_one():
    from amgen.runtime import loader

    spec = mc.make_spec("paper-trajectory", None, None, 1, ("on",), 1.0)
    c = mc._context(spec)
    desc = c.desc
    module, pp = loader.python_module(desc), c.prepare(c.nominal)
    q = np.random.default_rng(3).normal(size=(desc.n, 40)) * 2
    stacked = c.mass_matrix(q, pp)
    for i in range(40):  # the same operations; numpy's vectorised sin/cos may differ from
        # math's in the last bit, which the few products after them keep within 1e-14
        np.testing.assert_allclose(
            stacked[i], module.mass_matrix(q[:, i], pp), rtol=1e-14, atol=1e-300
        )


def test_bound_check_recursion():
    """With the current reading, eq. 82 is an identity for the delta computed from the signals,
    so the measured error cannot exceed eq. 89 (up to the decay of the initial error); a
    synthetic check with a known constant Omega, M and bounded delta."""
    rng = np.random.default_rng(0)
    K, n, T0 = 400, 3, 0.1
    Omega, sigma = np.array([0.8, 0.6, 0.7]), np.full(3, 1e9)  # sigma huge: Omega(k) ~ 0
    M = np.tile(np.diag([2.0, 4.0, 1.0]), (K, 1, 1))
    mu_K = np.zeros((K, n))
    mu = rng.normal(size=(K, n)) * 0.01
    out = mc.bound_check(mu, mu_K, M, Omega, sigma, T0, current=True)
    assert out["k_Omega"] == pytest.approx(1.0, abs=1e-8)  # Omega(k) ~ 0: no bound worth having
    sigma = np.full(3, 1.0)
    out = mc.bound_check(mu, mu_K, M, Omega, sigma, T0, current=True)
    assert out["bound_holds"] and out["bound_holds_2h"]
    assert out["k_M"] == pytest.approx(1.0)  # sigma_max(M^-1) = 1 / min(diag)


def _gram_minima(M, starts):
    """The definition: eigvalsh on every Gram matrix M(k)^T M(k), minimum from each start."""
    lam = np.linalg.eigvalsh(np.matmul(M.transpose(0, 2, 1), M))[:, 0]
    return {a: lam[a:].min() for a in starts}


def test_k_M_on_real_runs_is_the_eigvalsh_minimum_and_the_svd_one(monkeypatch):
    """k_M is computed on a few instants chosen by certified bounds: on the mass matrices of real
    runs (both laws, the transient and the steady part) it must be the very float that eigvalsh
    on all of them gives (max_k 1 / sqrt(lambda_min(k))), and 1 / sigma_min from the SVD to
    1e-12 (eigvalsh on M^T M is accurate to eps cond(M)^2 ~ 1e-13 relative, cond(M) ~ 18)."""
    seen = []
    original = mc.gram_min_eigenvalue
    monkeypatch.setattr(
        mc, "gram_min_eigenvalue", lambda M, starts: seen.append(M.copy()) or original(M, starts)
    )
    spec = mc.make_spec("paper-trajectory", None, None, 7, ("on", "current"), 30.0)
    rows = [mc.simulate_run(spec, r)[0] for r in range(3)]
    assert len(seen) == 2 * len(rows)
    for i, M in enumerate(seen):
        row, label, half = rows[i // 2], ("on", "current")[i % 2], len(M) // 2
        assert original(M, (0, half)) == _gram_minima(M, (0, half))
        lam = np.linalg.eigvalsh(np.matmul(M.transpose(0, 2, 1), M))[:, 0]
        assert row[f"{label}_k_M"] == np.max(1.0 / np.sqrt(lam))
        assert row[f"{label}_k_M_2h"] == np.max(1.0 / np.sqrt(lam[half:]))
        sigma = np.linalg.svd(M, compute_uv=False)[:, -1]
        assert row[f"{label}_k_M"] == pytest.approx(1 / sigma.min(), rel=1e-12)
        assert row[f"{label}_k_M_2h"] == pytest.approx(1 / sigma[half:].min(), rel=1e-12)


@pytest.mark.parametrize("case", ["smooth", "degenerate", "rough"])
def test_k_M_bounds_never_drop_the_minimum(case):
    """Synthetic runs that the bounds find hard: nearly flat smallest singular value (ties to
    1e-12), two equal smallest singular values (no gap: Temple's bound fails, every instant is
    computed), matrices that jump from instant to instant (Weyl's gap fails)."""
    rng = np.random.default_rng(5)
    K, n = 777, 5
    t = np.linspace(0, 1, K)[:, None, None]
    base = np.diag([3.0, 2.0, 1.0, 0.5, 0.4])
    if case == "degenerate":
        base = np.diag([3.0, 2.0, 1.0, 0.4, 0.4])
    drift = rng.normal(size=(n, n)) * 1e-3
    M = base + t * drift + np.sin(40 * t) * drift.T * 1e-9
    if case == "rough":
        M = M + rng.normal(size=(K, n, n)) * 0.05
    starts = (0, K // 2, K - 3)
    assert mc.gram_min_eigenvalue(M, starts) == _gram_minima(M, starts)


def test_bound_holds_for_the_current_reading_in_every_run(local_study):
    """Guaranteed by the identity (module docstring); the printed law is only reported."""
    table = rows(local_study[0])
    assert all(r["current_bound_holds"] and r["current_bound_holds_2h"] for r in table)
    for r in table:
        assert 0 < r["on_k_Omega"] < 1 and r["on_k_M"] > 0 and r["on_bound"] > 0


def test_python_api(tmp_path):
    import amgen

    summary = amgen.montecarlo(
        "paper-trajectory", 2, tmp_path, duration=2.0, workers=1, compensation="current"
    )
    assert summary["runs"] == 2 and set(summary["variants"]) == {"current"}
    assert [r["run"] for r in rows(tmp_path)] == [0, 1]
