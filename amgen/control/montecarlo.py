"""``amgen montecarlo``: many closed-loop runs under sampled uncertainty, on Dask, with the paper's
robustness bound (section 6.2.2, eq. 89) checked run by run.

Each run ``r`` draws its plant parameters, wind, noise level and initial offsets (:mod:`vary`)
from ``SeedSequence(seed, spawn_key=(r,))`` and runs the scenario's whole loop in generated C
(``CLoopLibrary``) once per *variant*: ``on`` (eq. 78 as printed), ``current`` (the Omega term on
``mu_K(k-1) - mu(k)``, README), ``off`` (kinematic controller alone) and ``switch:T``. The loops
go through ``am_<sid>_simulate_lanes`` four at a time, whichever runs they belong to: the control
steps are the firmware's C, loop by loop, and the plants advance side by side in one vector
register (the same operations, libm's sin and cos lane by lane: a loop is ``am_<sid>_simulate``'s
to the last bit). A run's row depends on its index only, never on the batching, its lane, the
number of workers or the scheduler.

The bound, per run and per compensated variant (signals of the simulation itself; q, mu are the
plant's true state, the log's reading minus the noise drawn):

* velocity error ``mu~(k) = mu_K(k-1) - mu(k)``: what the command held on [t_k-1, t_k) left at
  t_k. It is the paper's ``mu_K(k) - mu(k)`` with eq. 77's timing (the command acts before mu is
  measured): under the zero-order hold the velocity that command k produces is mu(k+1);
* ``delta(k)`` (eq. 81) = the law evaluated with the plant's true model at the true state minus
  the command that the true model (eq. 77, forward Euler over the hold) needs for the velocity
  step observed: ``M(q(k)) [mu_K(k) - mu_K(k-1) + Omega(k) e(k) - (mu(k+1) - mu(k))] / T0`` with
  the variant's ``e(k)`` (``mu_K(k-1) - mu(k-1)`` printed, ``mu_K(k-1) - mu(k)`` current). It
  gathers wind, the controller's model error, sensor noise, saturation and RK4-vs-Euler; C mu and
  g cancel. For the current reading this makes eq. 82 an identity,
  ``mu~(k+1) = (I - Omega(k)) mu~(k) + T0 M(k)^-1 delta(k)``, so eq. 89 must hold up to the decay
  of the initial error; for the printed law eq. 82 does not hold (README: eq. 80 under a
  zero-order hold) and the check says whether the bound survives anyway;
* ``k_Omega = max_k lambda_max(I - Omega(k))``, ``k_M = max_k sigma_max(M(q(k))^-1)``,
  ``k_delta = max_k ||delta(k)||``, bound ``T0 k_M k_delta / (1 - k_Omega)``, compared with
  ``sup ||mu~(k)||`` over the second half. The constants are taken along the whole run (eq. 89 as
  stated) and, sharper, over the second half only (``*_2h`` columns: the ultimate bound of the
  second half, whose own transient ``k_Omega^j ||mu~(k0)||`` is included).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from amgen import atomic, progress
from amgen.control import vary as vary_mod
from amgen.control.scenario import load_scenario
from amgen.control.simulate import (
    LANE_COUNT,
    CLoopLibrary,
    Disturbances,
    _orientation_error,
    _sequences,
    parse_compensation,
)
from amgen.errors import AmgenInputError
from amgen.model.description import load_description
from amgen.model.parameters import resolve_parameters
from amgen.runtime import loader

DEFAULT_VARIANTS = ("on", "current", "off")
WORST_LOGS = 3

# --------------------------------------------------------------------------------------------
# The study's specification (a small picklable dict shipped to every task)


def variant_label(v: str) -> str:
    return v.replace("switch:", "switch").replace(".", "p")


def parse_variants(text: str | None) -> tuple[str, ...]:
    parts = tuple(p.strip() for p in (text or ",".join(DEFAULT_VARIANTS)).split(",") if p.strip())
    if not parts:
        raise AmgenInputError("--compensation: empty list")
    for p in parts:
        if p != "current":
            parse_compensation(p)  # raises on anything else
    if len(set(parts)) != len(parts):
        raise AmgenInputError(f"--compensation: {text!r} lists a variant twice")
    return parts


def make_spec(
    scenario: str,
    robot: str | None,
    vary_file: str | None,
    seed: int,
    variants: tuple[str, ...],
    duration: float | None,
) -> dict:
    desc = load_description(robot) if robot else None
    s = load_scenario(scenario, desc.n if desc else None)
    desc = desc or load_description(s.robot)
    if duration is not None and not (0 < duration <= s.duration):
        raise AmgenInputError(f"--duration: must be in (0, {s.duration}] s, got {duration}")
    vary_path = vary_file or str(vary_mod.bundled_vary())
    vary = vary_mod.load_vary(vary_path, desc)
    return {
        "scenario": scenario,
        "robot": robot,
        "seed": int(seed),
        "variants": list(variants),
        "duration": float(duration or s.duration),
        "vary": vary,
        "scenario_name": s.name,
        "robot_name": desc.name,
        "n": desc.n,
    }


# --------------------------------------------------------------------------------------------
# Per worker process: the scenario, the description and the built C loop, loaded once

_CACHE: dict = {}


@dataclasses.dataclass
class _Context:
    """What a worker process loads once per study: the scenario and robot, the built C loop, the
    nominal parameters (the controller's model, prepared once for the loop), the generated batch
    mass matrix, and a loop config per variant (the C loop reads structs it is given as const)."""

    scenario: object
    desc: object
    lib: CLoopLibrary
    nominal: dict
    controller: object
    mass_matrix: object
    prepare: object
    configs: dict = dataclasses.field(default_factory=dict)

    def config(self, variant: str):
        if variant not in self.configs:
            compensation = "on" if variant == "current" else variant
            self.configs[variant] = self.lib.config(compensation, variant == "current")
        return self.configs[variant]


def _context(spec: dict) -> _Context:
    key = (spec["scenario"], spec["robot"])
    if key not in _CACHE:
        desc = load_description(spec["robot"]) if spec["robot"] else None
        s = load_scenario(spec["scenario"], desc.n if desc else None)
        desc = desc or load_description(s.robot)
        lib = CLoopLibrary(s, desc)
        nominal = resolve_parameters(desc, None)
        mass_matrix, prepare = _vector_mass_matrix(desc)
        _CACHE[key] = _Context(s, desc, lib, nominal, lib.prepare(nominal)[1], mass_matrix, prepare)
    return _CACHE[key]


def _vector_mass_matrix(desc):
    """The generated Python ``mass_matrix(q, pp)`` on many states at once (its batch form, the
    same expressions vectorized): q of shape (n, K), one state per column; returns (K, n, n)."""
    module = loader.python_module(desc)

    def evaluate(q: np.ndarray, pp) -> np.ndarray:
        return np.asarray(module.mass_matrix(np.ascontiguousarray(q.T), pp), dtype=float)

    return evaluate, module.prepare


def run_seeds(seed: int, run: int) -> tuple[np.random.Generator, int]:
    """The generator of run ``run``'s draw and the seed of its disturbance sequences."""
    draw = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, 0)))
    words = np.random.SeedSequence(seed, spawn_key=(run, 1)).generate_state(2, np.uint32)
    return draw, int(words[0]) << 32 | int(words[1])


def _plant_parameters(nominal: dict, factors: dict) -> dict:
    values = {k: (list(v) if isinstance(v, list) else v) for k, v in nominal.items()}
    for name, f in factors.items():
        if isinstance(f, list):
            values[name] = [a * b for a, b in zip(values[name], f)]
        else:
            values[name] = values[name] * f
    return values


@dataclasses.dataclass
class _RunInputs:
    """What one run simulates: its sampled columns, the plant (prepared for the C loop and for
    the generated Python), the noise drawn, and its loops, one per variant, as
    ``CLoopLibrary.run_lanes`` takes them."""

    row: dict
    plant_pp: object
    noise_q: np.ndarray
    noise_mu: np.ndarray
    loops: list


def _run_inputs(c: _Context, spec: dict, run: int, steps: int) -> _RunInputs:
    s, n = c.scenario, c.desc.n
    rng, dist_seed = run_seeds(spec["seed"], run)
    draw = vary_mod.sample(spec["vary"], rng, c.nominal, n)
    plant = resolve_parameters(c.desc, _plant_parameters(c.nominal, draw["factors"]))
    noise = spec["vary"]["noise"]
    scale = draw["noise_scale"]
    dist = Disturbances(
        wind_steady=draw["wind_steady"],
        gust_sigma=draw["gust_sigma"],
        gust_tau=draw["gust_tau"],
        noise_q=tuple(scale * v for v in noise["base_q"]) if noise and scale > 0 else (),
        noise_mu=tuple(scale * v for v in noise["base_mu"]) if noise and scale > 0 else (),
        seed=dist_seed,
    )
    sequences = [np.ascontiguousarray(a) for a in _sequences(dist, steps, n, s.T0)]
    initial = (
        tuple(a + b for a, b in zip(s.q0, draw["q0_offset"])),
        tuple(a + b for a, b in zip(s.mu0, draw["mu0_offset"])),
    )
    plant_c = c.lib.prepare(plant)[1]
    return _RunInputs(
        row={"run": run, **vary_mod.sampled_columns(draw, c.desc)},
        plant_pp=c.prepare(plant),
        noise_q=sequences[1],
        noise_mu=sequences[2],
        loops=[(c.config(v), plant_c, c.controller, initial, sequences) for v in spec["variants"]],
    )


def simulate_runs(spec: dict, runs, keep_log: bool = False) -> list[tuple[dict, dict]]:
    """The runs, every variant of each: per run (row, logs by variant label if ``keep_log``).
    The loops go through the C loop ``LANE_COUNT`` at a time, whichever runs they belong to (a
    loop's result depends on its own inputs only), a few runs at a time so that memory stays
    bounded."""
    c = _context(spec)
    steps = int(round(spec["duration"] / c.scenario.T0)) + 1
    runs, out = list(runs), []
    for first in range(0, len(runs), LANE_COUNT):
        inputs = [_run_inputs(c, spec, r, steps) for r in runs[first : first + LANE_COUNT]]
        loops = [loop for i in inputs for loop in i.loops]
        results = []
        for j in range(0, len(loops), LANE_COUNT):
            results += c.lib.run_lanes(loops[j : j + LANE_COUNT], steps)
        variants = len(spec["variants"])
        for i, run in enumerate(inputs):
            mine = results[i * variants : (i + 1) * variants]
            out.append(_row(c, spec, run, mine, keep_log))
    return out


def simulate_run(spec: dict, run: int, keep_log: bool = False) -> tuple[dict, dict]:
    """One run, every variant: (row, logs by variant label if ``keep_log``)."""
    return simulate_runs(spec, [run], keep_log)[0]


def _row(c: _Context, spec: dict, inputs: _RunInputs, results: list, keep_log: bool):
    """A run's row (and logs) from its loops' results, variant by variant."""
    s, n = c.scenario, c.desc.n
    row, logs = dict(inputs.row), {}
    for variant, result in zip(spec["variants"], results):
        label = variant_label(variant)
        if isinstance(result, RuntimeError):  # a non-finite state: the run diverged
            row[f"{label}_failed"] = str(result)
            continue
        log, true_xi, saturated = result
        row[f"{label}_failed"] = ""
        metrics = _metrics(log, true_xi, saturated, s, c.desc)
        row.update({f"{label}_{k}": v for k, v in metrics.items()})
        if variant in ("on", "current"):
            q = log[:, 1 : 1 + n] - inputs.noise_q
            mu = log[:, 1 + n : 1 + 2 * n] - inputs.noise_mu
            mu_K = log[:, 1 + 2 * n : 1 + 3 * n]
            M = c.mass_matrix(q.T, inputs.plant_pp)
            bound = bound_check(
                mu, mu_K, M, np.array(s.Omega), np.array(s.sigma_mu), s.T0, variant == "current"
            )
            row.update({f"{label}_{k}": v for k, v in bound.items()})
        if keep_log:
            logs[label] = log
    return row, logs


def _metrics(log, true_xi, saturated, s, desc) -> dict:
    xi_d = log[:, -4:]
    position = np.linalg.norm(xi_d[:, :3] - true_xi[:, :3], axis=1)
    orientation = _orientation_error(xi_d[:, 3], true_xi[:, 3])
    n = desc.n
    q_final = log[-1, 1 : 1 + n]
    return {
        "rmse_position": float(np.sqrt(np.mean(position**2))),
        "rmse_orientation": float(np.sqrt(np.mean(orientation**2))),
        "rmse_position_second_half": float(np.sqrt(np.mean(position[len(position) // 2 :] ** 2))),
        "final_position_error": float(position[-1]),
        "final_orientation_error": float(abs(orientation[-1])),
        "max_final_joint_error": float(np.max(np.abs(np.array(s.q_d) - q_final[4:]))),
        "saturated_instants": int(np.sum(saturated)),
    }


def bound_check(mu, mu_K, M, Omega, sigma_mu, T0, current: bool) -> dict:
    """Eq. 89 for one run (module docstring). Arrays: (K, n) signals, (K, n, n) M(q(k))."""
    K = len(mu)
    mu_Kp = np.vstack([mu_K[:1], mu_K[:-1]])  # mu_K(k-1), with mu_K(-1) = mu_K(0)
    mu_p = np.vstack([mu[:1], mu[:-1]])  # mu(k-1), with mu(-1) = mu(0)
    e_law = mu_Kp - (mu if current else mu_p)
    omega = Omega / (sigma_mu + np.abs(e_law))  # diag Omega(k), (K, n)
    step = mu_K - mu_Kp + omega * e_law  # what the law asks of mu(k+1) - mu(k)
    need = (step[:-1] - (mu[1:] - mu[:-1])) / T0  # k = 0 .. K-2
    delta = np.einsum("kij,kj->ki", M[:-1], need)
    delta_norm = np.linalg.norm(delta, axis=1)
    minv_delta = np.linalg.norm(need, axis=1)  # ||M(k)^-1 delta(k)||: M^-1 delta = need exactly
    k_omega_k = np.max(1.0 - omega, axis=1)  # lambda_max(I - Omega(k)), Omega diagonal
    err = np.linalg.norm(mu_Kp - mu, axis=1)  # ||mu~(k)||, mu~(k) = mu_K(k-1) - mu(k)
    half = K // 2
    # sigma_max(M^-1) = 1 / sigma_min(M) and sigma_min(M)^2 = lambda_min(M^T M), so
    # max_k sigma_max(M(k)^-1) = 1 / sqrt(min_k lambda_min): sqrt and the division are correctly
    # rounded, hence monotone, and this is the float that the maximum over the instants gives
    lam_min = gram_min_eigenvalue(M, (0, half))
    out = {}
    for suffix, lo in (("", 0), ("_2h", half)):
        k_O = float(np.max(k_omega_k[lo:]))
        k_M = float(1.0 / np.sqrt(lam_min[lo]))
        k_d = float(np.max(delta_norm[lo:]))
        bound = T0 * k_M * k_d / (1 - k_O) if k_O < 1 else math.inf
        if suffix:  # the second half's own transient: k_O^j ||mu~(k0)|| + bound (1 - k_O^j)
            j = np.arange(K - half)
            envelope = k_O**j * err[half] + bound * (1 - k_O**j)
            out["bound_holds_2h"] = bool(np.all(err[half:] <= envelope * (1 + 1e-9) + 1e-12))
        out[f"k_Omega{suffix}"], out[f"k_M{suffix}"], out[f"k_delta{suffix}"] = k_O, k_M, k_d
        out[f"bound{suffix}"] = bound
        # eq. 84 before its product of norms: the same bound with max ||M^-1 delta|| for k_M k_delta
        out[f"bound_sharp{suffix}"] = (
            T0 * float(np.max(minv_delta[lo:])) / (1 - k_O) if k_O < 1 else math.inf
        )
    sup_k = half + int(np.argmax(err[half:]))
    out["sup_error"] = float(err[sup_k])
    out["sup_error_time"] = float(sup_k * T0)
    out["sup_error_channel"] = int(np.argmax(np.abs(mu_Kp[sup_k] - mu[sup_k])))
    out["delta_max_time"] = float(np.argmax(delta_norm) * T0)
    out["delta_max_channel"] = int(np.argmax(np.abs(delta[np.argmax(delta_norm)])))
    out["bound_holds"] = bool(out["sup_error"] <= out["bound"] * (1 + 1e-9))
    return out


# k_M (eq. 89): the smallest eigenvalue of the Gram matrices M(k)^T M(k), exactly, on a few of them

ANCHOR_STEP = 50  # instants per anchor of the bounds (one symmetric eigendecomposition each)


def gram_min_eigenvalue(M: np.ndarray, starts) -> dict:
    """{start: min over k >= start of lambda_min(M(k)^T M(k))}, M of shape (K, n, n): the value
    that ``np.linalg.eigvalsh`` gives on every Gram matrix (the definition of k_M, eq. 89, as
    sigma_min(M)^2; eps cond(M)^2 relative, 6e-14 measured on the paper robot, cond(M) ~ 18),
    computed on the few instants that can reach that minimum.

    Every instant gets an upper bound rho(k) >= lambda_min(k) (a Rayleigh quotient) and a lower
    bound (Temple's inequality, :func:`_temple`), sharpened where it does not settle the
    question. An instant whose lower bound exceeds the smallest rho of the range by more than
    the eigensolver's error cannot be the minimum that eigvalsh finds; the others (at least the
    one of the smallest rho, and every one whose bound failed) go through eigvalsh, the same
    LAPACK call per matrix as on the whole batch, so the minimum is bit-identical. Along a run
    M(q) moves slowly and its two smallest singular values are apart (paper robot: 0.134 and
    0.142), so a few instants remain of 1,501.
    """
    with np.errstate(all="ignore"):  # a degenerate bound is NaN or -inf: its instant stays in
        anchors = _Anchors(M, ANCHOR_STEP)
        rho, lower = _temple(M, np.arange(len(M)), anchors, refine=False)
        index = _candidates(rho, lower, starts, anchors.slack)
        sharper = _temple(M[index], index, anchors, refine=True)
        rho[index] = np.minimum(rho[index], sharper[0])  # both are bounds: the tighter ones
        lower[index] = np.maximum(lower[index], sharper[1])
        index = _candidates(rho, lower, starts, anchors.slack)
    Mc = M[index]
    lam = np.linalg.eigvalsh(np.matmul(Mc.transpose(0, 2, 1), Mc))[:, 0]
    return {a: np.min(lam[index >= a]) for a in starts}


def _candidates(rho, lower, starts, slack) -> np.ndarray:
    """The instants that may hold the minimum of some range k >= start: a lower bound not above
    the range's smallest upper bound, give or take the eigensolver's error (``slack``) and the
    rounding of rho and of the bound (a few eps relative; 1e-10 is generous)."""
    keep = np.zeros(len(rho), dtype=bool)
    for a in starts:
        keep[a:] |= ~(lower[a:] > np.min(rho[a:]) * (1 + 1e-10) + slack)
    return np.flatnonzero(keep)


class _Anchors:
    """Every ``step``-th instant a: the eigendecomposition (w, U) of its Gram matrix, and per
    instant k, a lower bound beta(k) on lambda_2(G(k)) from Weyl's inequality for singular values:
    sigma_2(M(k)) >= sigma_2(M(a)) - ||M(k) - M(a)||_2 >= sigma_2(M(a)) - ||M(k) - M(a)||_F."""

    def __init__(self, M: np.ndarray, step: int):
        K = len(M)
        self.block = np.arange(K) // step
        Ma = M[::step]
        self.w, self.U = np.linalg.eigh(np.matmul(Ma.transpose(0, 2, 1), Ma))
        d = (M - Ma[self.block]).reshape(K, -1)
        distance = np.sqrt(np.einsum("ki,ki->k", d, d))  # ||M(k) - M(a)||_F
        self.beta = np.maximum(np.sqrt(self.w[self.block, 1]) - distance, 0.0) ** 2
        # eigvalsh is backward stable: its eigenvalues are within a small multiple of
        # n eps ||G|| of the exact ones (16 n eps is generous); ||G(k)|| by Weyl on sigma_max
        largest = (np.sqrt(np.max(self.w[:, -1])) + np.max(distance)) ** 2
        self.slack = 16 * M.shape[1] * np.finfo(float).eps * largest


def _rayleigh(M: np.ndarray, v: np.ndarray):
    """Per instant, for unit vectors v(k): rho = v^T G v = ||M v||^2 and the residual G v - rho v
    of the Gram matrix G = M^T M (not formed)."""
    Mv = np.einsum("kij,kj->ki", M, v)
    rho = np.einsum("ki,ki->k", Mv, Mv)
    return rho, np.einsum("kji,kj->ki", M, Mv) - rho[:, None] * v


def _temple(M: np.ndarray, index: np.ndarray, anchors: _Anchors, refine: bool):
    """(rho, lower) for the instants ``index`` (M: their matrices): rho >= lambda_min(G) >=
    lower, G = M^T M.

    The vector is the smallest eigenvector of the instant's anchor; ``refine``: improved by one
    step of first-order perturbation theory in the anchor's eigenbasis (v - sum_i>1 u_i u_i^T r /
    (w_i - rho), r the residual). Temple's inequality (Parlett, The Symmetric Eigenvalue
    Problem, sec. 10.5): for a unit v with rho = v^T G v < beta <= lambda_2(G),
    lambda_min(G) >= rho - ||G v - rho v||^2 / (beta - rho); second order in the residual,
    hence tight. Where rho >= beta the bound is -inf (no gap certified: computed exactly).
    """
    block, beta = anchors.block[index], anchors.beta[index]
    v = anchors.U[block, :, 0]
    rho, res = _rayleigh(M, v)
    if refine:
        U, w = anchors.U[block], anchors.w[block]
        coefficients = np.einsum("kij,ki->kj", U, res) / (w - rho[:, None])
        coefficients[:, 0] = 0.0  # r is orthogonal to the anchor's own eigenvector
        v = v - np.einsum("kij,kj->ki", U, coefficients)
        v = v / np.sqrt(np.einsum("ki,ki->k", v, v))[:, None]
        rho, res = _rayleigh(M, v)
    lower = np.where(rho < beta, rho - np.einsum("ki,ki->k", res, res) / (beta - rho), -np.inf)
    return rho, lower


def run_batch(spec: dict, start: int, stop: int) -> dict:
    """A Dask task: runs start .. stop-1 (rows in run order) and the CPU time they took in this
    worker process (for the throughput report: CPU per run does not depend on the load)."""
    cpu = time.process_time()
    rows = [row for row, _ in simulate_runs(spec, range(start, stop))]
    return {"rows": rows, "cpu_seconds": time.process_time() - cpu}


# --------------------------------------------------------------------------------------------
# The study: Dask tasks of batches, rows streamed to Parquet in run order


def batch_size(runs: int, workers: int, group: int = 1) -> int:
    """Enough batches to keep every worker busy and the bar moving (about 8 per worker), at most
    50 runs (a few seconds) per task so that the scheduler overhead stays negligible; whole
    groups of ``group`` runs (the C loop's lanes: a task's last group fills them with fewer)."""
    size = max(1, min(50, math.ceil(runs / (8 * max(1, workers)))))
    return max(group, size // group * group)


def batches(runs: int, workers: int, group: int = 1) -> list[tuple[int, int]]:
    """(start, stop) of every task: ``batch_size`` runs each, then shrinking towards the end
    (at most an eighth of what is left per worker, down to one group of runs) so that the
    workers finish together instead of one idling while another works through its last full
    batch. Every task but the last holds whole groups."""
    size, bounds, start = batch_size(runs, workers, group), [], 0
    while start < runs:
        share = (runs - start) // (8 * max(1, workers)) // group * group
        n = min(max(group, min(size, share)), runs - start)
        bounds.append((start, start + n))
        start += n
    return bounds


def _client(scheduler: str | None, workers: int):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s"), None
    # dashboard_address ":0": the scheduler's HTTP server starts anyway; on a random port it never
    # warns that 8787 is taken by another cluster
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        host="127.0.0.1",
        silence_logs=40,
    )
    return Client(cluster), cluster


def _arrow_table(rows: list[dict], schema=None):
    import pyarrow as pa

    return pa.Table.from_pylist(rows, schema=schema)


def run_study(
    scenario: str,
    runs: int,
    out: Path,
    robot: str | None = None,
    seed: int = 1,
    vary_file: str | None = None,
    compensation: str | None = None,
    scheduler: str | None = None,
    workers: int = 2,
    quiet: bool = False,
    duration: float | None = None,
    worst: int = WORST_LOGS,
) -> dict:
    """The whole study; returns the summary (also in ``out/summary.json``)."""
    import pyarrow.parquet as pq

    if runs < 1:
        raise AmgenInputError("--runs must be at least 1")
    if workers < 1:
        raise AmgenInputError("--workers must be at least 1")
    variants = parse_variants(compensation)
    spec = make_spec(scenario, robot, vary_file, seed, variants, duration)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if not scheduler:
        _context(spec)  # build the loop once here, before the workers look for it in the cache
    client, cluster = _client(scheduler, workers)
    ready, ready_cpu = time.perf_counter(), time.process_time()
    path, tmp = out / "runs.parquet", out / ".runs.parquet.tmp"
    try:
        # every worker thread of the cluster (scheduler_info lists only the first few workers)
        n_workers = max(1, sum(client.nthreads().values())) if scheduler else workers
        bounds = batches(runs, n_workers, LANE_COUNT)
        size = bounds[0][1] - bounds[0][0]  # the largest
        spec_future = client.scatter(spec, broadcast=True)
        window = 4 * n_workers  # batches in flight: memory is bounded whatever N
        writer, pending, done, submitted, schema, task_cpu = None, {}, {}, 0, None, 0.0
        from dask.distributed import as_completed

        queue = as_completed()
        futures = {}
        while submitted < min(window, len(bounds)):
            a, b = bounds[submitted]
            f = client.submit(run_batch, spec_future, a, b, pure=False)
            futures[f.key], pending[f.key] = submitted, f
            queue.add(f)
            submitted += 1
        next_to_write = 0
        with progress.bar(runs, "montecarlo", "run", quiet) as bar:
            for f in queue:
                index = futures.pop(f.key)
                pending.pop(f.key)
                result = f.result()
                done[index] = result["rows"]
                task_cpu += result["cpu_seconds"]
                bar.update(len(done[index]))
                f.release()
                while next_to_write in done:
                    rows = done.pop(next_to_write)
                    table = _arrow_table(rows, schema)
                    if writer is None:
                        schema = table.schema
                        writer = pq.ParquetWriter(tmp, schema)
                    writer.write_table(table)
                    next_to_write += 1
                if submitted < len(bounds):
                    a, b = bounds[submitted]
                    g = client.submit(run_batch, spec_future, a, b, pure=False)
                    futures[g.key], pending[g.key] = submitted, g
                    queue.add(g)
                    submitted += 1
        writer.close()
        tmp.replace(path)
        finished, client_cpu = time.perf_counter(), time.process_time() - ready_cpu
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - started
    summary = summarize_study(path, spec, runs, wall, scheduler, n_workers, size)
    summary["execution"].update(
        {
            "startup_seconds": ready - started,
            "runs_seconds": finished - ready,
            "runs_per_second_excluding_startup": runs / (finished - ready),
            "task_cpu_seconds": task_cpu,
            "cpu_seconds_per_run": task_cpu / runs,
            "cpu_share": task_cpu / ((finished - ready) * n_workers),
            # this process over the runs: the client, the Parquet writer and, for a local
            # cluster, the scheduler, all competing with the workers for the cores
            "client_cpu_seconds": client_cpu,
        }
    )
    write_worst_logs(spec, path, out, summary, worst)
    atomic.write_json(out / "summary.json", summary)
    figures(path, spec, out)
    atomic.write_text(out / "report.md", report(summary, spec))
    return summary


# --------------------------------------------------------------------------------------------
# After the runs: summary, worst runs' logs, figures, report (a few columns read back)

QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 1.0)
METRICS = (
    "rmse_position",
    "rmse_orientation",
    "rmse_position_second_half",
    "final_position_error",
    "final_orientation_error",
    "max_final_joint_error",
    "saturated_instants",
)
BOUND_COLUMNS = (
    "sup_error",
    "bound",
    "bound_2h",
    "bound_sharp",
    "bound_sharp_2h",
    "k_Omega",
    "k_M",
    "k_delta",
)


def _columns(path: Path, names) -> dict:
    import pyarrow.parquet as pq

    present = set(pq.read_schema(path).names)
    table = pq.read_table(path, columns=[c for c in names if c in present])
    return {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}


def summarize_study(
    path: Path, spec: dict, runs: int, wall: float, scheduler, workers: int, size: int
) -> dict:
    labels = [variant_label(v) for v in spec["variants"]]
    wanted = ["run"] + [
        f"{lb}_{c}"
        for lb in labels
        for c in METRICS
        + BOUND_COLUMNS
        + ("failed", "bound_holds", "bound_holds_2h", "sup_error_time", "sup_error_channel")
    ]
    cols = _columns(path, wanted)
    variants = {}
    for v, lb in zip(spec["variants"], labels):
        failed = cols[f"{lb}_failed"] != ""
        entry = {"failed_runs": int(failed.sum()), "quantiles": {}}
        for c in METRICS + (BOUND_COLUMNS if f"{lb}_bound" in cols else ()):
            x = cols[f"{lb}_{c}"][~failed].astype(float)
            x = x[np.isfinite(x)]
            if len(x):
                entry["quantiles"][c] = {
                    f"q{round(q * 100):02d}": float(np.quantile(x, q)) for q in QUANTILES
                }
                entry["quantiles"][c]["mean"] = float(np.mean(x))
        if f"{lb}_bound_holds" in cols:
            holds = cols[f"{lb}_bound_holds"][~failed].astype(bool)
            holds_2h = cols[f"{lb}_bound_holds_2h"][~failed].astype(bool)
            ratio = (cols[f"{lb}_sup_error"] / cols[f"{lb}_bound"])[~failed]
            sharp = (cols[f"{lb}_sup_error"] / cols[f"{lb}_bound_sharp"])[~failed]
            quantiles = lambda x: (
                {
                    f"q{round(q * 100):02d}": float(np.quantile(x, q))  # noqa: E731
                    for q in QUANTILES
                }
                if len(x)
                else {}
            )
            bad = np.flatnonzero(~cols[f"{lb}_bound_holds_2h"].astype(bool) & ~failed)
            entry["bound_check"] = {
                "fraction_holds": float(holds.mean()) if len(holds) else math.nan,
                "fraction_holds_second_half_constants": float(holds_2h.mean())
                if len(holds)
                else math.nan,
                "sup_error_over_bound": quantiles(ratio),
                "sup_error_over_sharp_bound": quantiles(sharp),
                "violations_second_half_constants": [
                    {
                        "run": int(cols["run"][i]),
                        "sup_error": float(cols[f"{lb}_sup_error"][i]),
                        "bound_2h": float(cols[f"{lb}_bound_2h"][i]),
                        "at_time": float(cols[f"{lb}_sup_error_time"][i]),
                        "channel": int(cols[f"{lb}_sup_error_channel"][i]),
                    }
                    for i in bad[:10]
                ],
            }
        variants[lb] = {"compensation": v, **entry}
    order = f"{labels[0]}_rmse_position"
    worst = np.argsort(-np.nan_to_num(cols[order].astype(float), nan=np.inf))[:WORST_LOGS]
    return {
        "scenario": spec["scenario_name"],
        "robot": spec["robot_name"],
        "runs": runs,
        "seed": spec["seed"],
        "duration": spec["duration"],
        "vary": spec["vary"]["path"],
        "variants": variants,
        "worst_runs": [int(cols["run"][i]) for i in worst],
        "worst_by": order,
        "execution": {
            "wall_seconds": wall,
            "runs_per_second": runs / wall,
            "scheduler": scheduler or "local",
            "workers": workers,
            "batch_size": size,
        },
    }


def write_worst_logs(spec: dict, path: Path, out: Path, summary: dict, worst: int) -> None:
    """Logs of the worst runs only, re-simulated here (a run depends on its index alone)."""
    from amgen.control.simulate import run_columns
    from amgen.logs import write_csv

    directory = out / "worst"
    for r in summary["worst_runs"][:worst]:
        _, logs = simulate_run(spec, r, keep_log=True)
        for label, log in logs.items():
            target = directory / f"run{r:06d}-{label}.csv"
            target.parent.mkdir(parents=True, exist_ok=True)
            write_csv(target, run_columns(spec["n"]), log)


def figures(path: Path, spec: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [variant_label(v) for v in spec["variants"]]
    cols = _columns(
        path,
        [
            f"{lb}_{c}"
            for lb in labels
            for c in ("rmse_position", "sup_error", "bound", "bound_2h", "failed")
        ],
    )
    fig, ax = plt.subplots(figsize=(7, 4))
    values = [cols[f"{lb}_rmse_position"][cols[f"{lb}_failed"] == ""] for lb in labels]
    finite = np.concatenate([v[np.isfinite(v)] for v in values])
    bins = np.geomspace(max(finite.min(), 1e-4), finite.max() * 1.01, 60) if len(finite) else 30
    for lb, v in zip(labels, values):
        ax.hist(v, bins=bins, alpha=0.55, label=f"compensation {lb}")
    ax.set_xscale("log")
    ax.set_xlabel("RMSE of the end-effector position [m]")
    ax.set_ylabel("runs")
    ax.set_title(f"{spec['scenario_name']}: {len(values[0])} runs")
    ax.legend()
    fig.tight_layout()
    atomic.save_figure(fig, out / "rmse_histogram.png", dpi=110)
    plt.close(fig)
    compensated = [lb for lb in labels if f"{lb}_bound" in cols]
    if not compensated:
        return
    fig, axes = plt.subplots(
        1, len(compensated), figsize=(5.5 * len(compensated), 4.6), squeeze=False
    )
    for ax, lb in zip(axes[0], compensated):
        ok = cols[f"{lb}_failed"] == ""
        sup, b, b2 = (cols[f"{lb}_{c}"][ok] for c in ("sup_error", "bound", "bound_2h"))
        ax.scatter(b, sup, s=4, alpha=0.5, label="constants along the run")
        ax.scatter(b2, sup, s=4, alpha=0.5, label="constants of the second half")
        lim = [min(np.min(sup), np.min(b2)) * 0.8, max(np.max(sup), np.max(b)) * 1.2]
        ax.plot(lim, lim, "k--", lw=1, label="sup = bound")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("eq. 89 bound  T0 k_M k_delta / (1 - k_Omega)  [velocity units]")
        ax.set_ylabel("measured sup ||mu~|| over the second half")
        ax.set_title(f"law: {'eq. 78 as printed' if lb == 'on' else lb}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    atomic.save_figure(fig, out / "bound_check.png", dpi=110)
    plt.close(fig)


def _q(entry, metric, key="q50"):
    return entry["quantiles"].get(metric, {}).get(key, math.nan)


def report(summary: dict, spec: dict) -> str:
    ex = summary["execution"]
    lines = [
        f"# Monte-Carlo study: {summary['scenario']} ({summary['robot']})",
        "",
        f"{summary['runs']} runs, seed {summary['seed']}, {summary['duration']} s each, "
        f"variations `{summary['vary']}`; wall time {ex['wall_seconds']:.1f} s "
        f"({ex['runs_per_second']:.2f} runs/s; {ex.get('runs_seconds', math.nan):.1f} s "
        f"without the cluster's start-up; {ex['workers']} workers, scheduler "
        f"{ex['scheduler']}, up to {ex['batch_size']} runs per task). Rows: `runs.parquet`.",
        "",
        "| compensation | failed | RMSE position median / q95 / max [m] | RMSE orientation "
        "median [rad] | final position error median / q95 [m] | saturated instants median |",
        "|---|---|---|---|---|---|",
    ]
    for lb, e in summary["variants"].items():
        lines.append(
            f"| {lb} | {e['failed_runs']} | {_q(e, 'rmse_position'):.4f} / "
            f"{_q(e, 'rmse_position', 'q95'):.4f} / {_q(e, 'rmse_position', 'q100'):.4f} | "
            f"{_q(e, 'rmse_orientation'):.4f} | {_q(e, 'final_position_error'):.4f} / "
            f"{_q(e, 'final_position_error', 'q95'):.4f} | "
            f"{_q(e, 'saturated_instants'):.0f} |"
        )
    lines += [
        "",
        "## The bound of eq. 89",
        "",
        "`sup ||mu~||` over the second half against `T0 k_M k_delta / (1 - k_Omega)` "
        "(amgen/control/montecarlo.py says how each term is computed).",
        "",
        "| law | holds (constants along the run) | holds (second half's constants) | "
        "sup / bound median, max | sup / sharp bound median, max | k_Omega median | "
        "k_M median | k_delta median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for lb, e in summary["variants"].items():
        b = e.get("bound_check")
        if not b:
            continue
        r, r2 = b["sup_error_over_bound"], b["sup_error_over_sharp_bound"]
        lines.append(
            f"| {'eq. 78 as printed' if lb == 'on' else lb} | {b['fraction_holds']:.1%} | "
            f"{b['fraction_holds_second_half_constants']:.1%} | {r.get('q50', math.nan):.3f}, "
            f"{r.get('q100', math.nan):.3f} | {r2.get('q50', math.nan):.3f}, "
            f"{r2.get('q100', math.nan):.3f} | {_q(e, 'k_Omega'):.3f} | {_q(e, 'k_M'):.3g} | "
            f"{_q(e, 'k_delta'):.3g} |"
        )
    for lb, e in summary["variants"].items():
        b = e.get("bound_check")
        if b and b["violations_second_half_constants"]:
            lines += [
                "",
                f"Violations ({lb}, second half's constants; first "
                f"{len(b['violations_second_half_constants'])}):",
                "",
            ]
            lines += [
                f"- run {v['run']}: sup {v['sup_error']:.4g} > bound {v['bound_2h']:.4g} "
                f"at t = {v['at_time']:.1f} s, largest in channel {v['channel']}"
                for v in b["violations_second_half_constants"]
            ]
    lines += [
        "",
        "Sharp bound: eq. 89 with `max ||M^-1 delta||` in place of `k_M k_delta` (eq. 84 "
        "before the product of norms).",
    ]
    lines += [
        "",
        "Figures: `rmse_histogram.png`, `bound_check.png`. Logs of the worst runs "
        f"(by {summary['worst_by']}): `worst/` (runs {summary['worst_runs']}).",
        "",
    ]
    return "\n".join(lines)
