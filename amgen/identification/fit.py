"""Identification of the reference-velocity model from logs (eqs. 51-53).

Model: ``mu_ref(t - d) = Y(q, mu, mu_dot) theta`` (the derived regressor; row i of theta divided by
Gp_i; d the per-channel input delay, :mod:`amgen.identification.structure`).

Acceleration. The paper estimates mu_dot through the first-order filter F(s) = lambda / (s + lambda)
applied to both sides. Here the filter is applied, twice, to the command and to the *regressor
itself*: ``F^2[mu_ref] = F^2[Y] theta`` holds identically for the nonlinear model, and F^2[Y] needs
no differentiation of mu because Y is affine in mu_dot (:meth:`_Problem._filtered_regressor`).
F^2 rather than F, so that the acceleration term lambda (F[X] - F^2[X]) is itself low-pass
filtered (errors in variables). The filters are integrated exactly between the real time stamps
(commands held and delayed; the measured signals along their reconstruction between samples,
:mod:`amgen.identification.reconstruction`: straight lines for the first fit, then the model's
cubic per period, :func:`_refined_lsq`), so irregular sampling is handled; the start-up
transient is projected out and its first STARTUP / lambda seconds left out. lambda defaults to
min(0.5 / T0, MAX_LAMBDA), see :class:`_Problem`.

Robustness: spikes and bursts of up to MAX_OUTLIER_RUN samples (:func:`reject_spikes`) are
replaced and counted; the Huber loss (default) down-weights large equation errors; a channel that
was not recorded (constant) is reported; a row whose command and velocity were not excited is not
identified (its entries keep the description's values, flagged).

Methods (:data:`amgen.identification.methods.METHODS`): ``lsq``, (robust) linear least squares row
by row (the rows have disjoint parameters) with column scaling, condition numbers and standard
errors; ``quasi-newton``, the paper's method: BFGS (scipy) on the same cost over all rows at once;
``output-error`` (:mod:`amgen.identification.output_error`); ``physical`` (:func:`physical_fit`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear, minimize

from amgen import atomic
from amgen.errors import AmgenInputError
from amgen.identification import reconstruction
from amgen.identification.baseline import fit_baseline
from amgen.identification.methods import DEFAULT_MAX_DELAY, DEFAULT_METHOD, METHODS
from amgen.identification.structure import (
    HUBER_K,
    delayed_held_filter,
    drop_placeholder,
    held_commands_at_period_ends,
    huber_weights,
    robust_scale,
)
from amgen.logs import MIN_SAMPLES, Log, check_informative, read_log
from amgen.model.description import RobotDescription
from amgen.runtime import loader

MAX_OUTLIER_RUN = 3  # samples: the longest burst replaced as an outlier


def reject_spikes(
    x: np.ndarray, threshold: float = 8.0, max_run: int = MAX_OUTLIER_RUN
) -> tuple[np.ndarray, int]:
    """Replace outliers, isolated spikes and bursts of up to ``max_run`` samples, by the straight
    line between their neighbours; return the count of replaced bursts.

    A burst leaves the line between its two neighbours in one direction, every sample of it by
    more than ``threshold`` robust deviations of the sample-to-sample change (at least 4
    quantisation steps) and by more than twice the neighbours' own difference: a fast but real
    transition (a step response) is not one, and neither is a pulse longer than ``max_run``
    samples. Outliers of the
    velocities must go before the fit: mu enters the regressor (leverage points that a robust
    loss on the residual cannot see once the filter has spread them)."""
    x = x.copy()
    steps = np.diff(x)
    values = np.unique(np.round(x, 12))
    quantum = float(np.min(np.diff(values))) if len(values) > 1 else 0.0
    scale = max(
        threshold * 1.4826 * float(np.median(np.abs(steps - np.median(steps)))), 4 * quantum, 1e-9
    )
    count = 0
    for run in range(1, max_run + 1):
        for k in range(1, len(x) - run):
            before, after = x[k - 1], x[k + run]
            line = before + (after - before) * np.arange(1, run + 1) / (run + 1)
            burst = x[k : k + run] - line
            if np.all(np.abs(burst) > max(scale, 2 * abs(after - before))) and (
                np.all(burst > 0) or np.all(burst < 0)
            ):
                x[k : k + run] = line
                count += 1
    return x, count


@dataclass
class Options:
    """Model structure, each part optional (see :mod:`amgen.identification.structure`)."""

    delay: str = "auto"  # "auto": per-channel input delay estimated from the data; "none"
    max_delay: float = DEFAULT_MAX_DELAY
    loss: str = "huber"  # "huber" (robust, IRLS) or "linear" (plain least squares)
    drop_placeholder: bool = True  # drop a placeholder first sample of zeros


@dataclass
class Identification:
    robot: str
    method: str
    lam: float
    names: list
    rows: list
    theta: np.ndarray
    std: np.ndarray
    identified: np.ndarray  # bool per theta
    condition: dict  # row -> condition number of the (column-scaled) regressor
    residual: dict  # row -> RMS of the fit residual
    column_rms: np.ndarray  # RMS of each regressor column: the effect of a unit of theta on mu_ref
    samples: int
    seconds: float
    notes: list
    delay: np.ndarray = None  # s, per channel (zeros without a delay)
    options: Options = None
    physical: dict = None  # method "physical": the fitted values (theta follows from them)
    downweighted: dict = None  # row -> samples the Huber loss down-weighted


# The filters start from the first sample's values; the mismatch of the initial states leaves a
# transient c1 exp(-lam t) + c2 lam t exp(-lam t) in F^2[mu_ref] - F^2[Y] theta (the cascade's
# free response). Both functions are projected out of every row (two nuisance parameters per row,
# so the transient costs no data), and the first STARTUP / lam seconds are left out as well.
STARTUP = 3.0
MAX_LAMBDA = 5.0  # rad/s, see _Problem
# Fits whose model reconstructs mu between the samples for the next (reconstruction module):
# each pass multiplies the reconstruction error by about the model's relative error (measured on
# noise-free logs: M 3.6e-3 -> 1.7e-4 -> 3e-5 at T0 = 0.1 s, 4e-5 -> 2e-8 at 0.01 s).
REFINEMENTS = 2


class _Problem:
    """Filtered data and the regressor at every sample, built once."""

    def __init__(self, desc: RobotDescription, log: Log, lam: float | None, options: Options):
        self.desc = desc
        self.log = log
        self.options = options
        self.model = loader.python_module(desc)
        self.pp = self.model.prepare()
        n = desc.n
        self.notes = list(log.notes)
        mu = log.mu.copy()
        for c in range(n):
            mu[:, c], spikes = reject_spikes(mu[:, c])
            if spikes:
                self.notes.append(
                    f"mu{c}: {spikes} spike(s) or burst(s) of up to "
                    f"{MAX_OUTLIER_RUN} samples replaced by the line between their "
                    "neighbours"
                )
        self.mu_clean = mu
        self.T0 = float(np.median(np.diff(log.t)))
        # lambda: the filter no longer biases the fit (the regressor itself is filtered), so it only
        # sets the bandwidth: high enough to keep the fastest dynamics in the data (servos with
        # time constants of ~0.1-0.2 s, 5-10 rad/s), below the sampling's Nyquist limit (0.5 / T0),
        # and no higher than needed: the acceleration estimate multiplies the reconstruction error
        # between samples and the noise by lam (with the model's reconstruction between samples
        # the default reaches the noise-free accuracy: README, accuracy table).
        self.lam = lam if lam else min(0.5 / self.T0, MAX_LAMBDA)
        self.keep = log.t >= log.t[0] + STARTUP / self.lam
        tau = self.lam * (log.t[self.keep] - log.t[0])
        E = np.column_stack([np.exp(-tau), tau * np.exp(-tau)])
        Q, _ = np.linalg.qr(E)
        self._transient = Q
        self.samples = int(self.keep.sum())
        if self.samples < MIN_SAMPLES:
            raise AmgenInputError(
                f"{log.path}: {self.samples} samples after the filter start-up; too few"
            )
        self._commands = {}
        self.tensors = None  # for the simulation of candidate models, built when first needed
        self.rows = [self.model.THETA_ROWS[j] for j in range(len(self.model.THETA_NAMES))]
        self.Y = self._filtered_regressor(*reconstruction.secant_slopes(log.t, mu))
        self.names = list(self.model.THETA_NAMES)
        self.theta0 = np.asarray(self.model.base_parameters(self.pp), float)
        self.excited = [
            bool(np.ptp(log.mu_ref[:, i]) > 0 or np.ptp(log.mu[:, i]) > 0) for i in range(n)
        ]
        for i, ok in enumerate(self.excited):
            if not ok:
                self.notes.append(
                    f"row {i} ({desc.velocities[i]}): neither commanded nor moving; not identified"
                )

    def _filtered_regressor(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """F^2[Y(q, mu, mu_dot)] at the kept samples, without differentiating mu, along the
        reconstruction of q and mu between the samples whose mu has the one-sided derivatives
        ``start`` and ``end`` in every period (:mod:`amgen.identification.reconstruction`).

        Y is affine in mu_dot: Y = Y(q, mu, 0) + X_dot - W with X = Y(q, 0, mu) - Y(q, 0, 0)
        (linear in its third argument) and W = d/dt of X at mu held, i.e. sum_j (d/dt B_j(q)) mu_j
        for B_j = Y(q, 0, e_j) - Y(q, 0, 0). For F = lam / (s + lam), F[x_dot] = lam (x - F[x])
        (the start-up transient aside), so F^2[X_dot] = lam (F[X] - F^2[X]) and

            F^2[Y] = F^2[Y(q, mu, 0)] + lam (F[X] - F^2[X]) - F^2[W].

        Filtering the regressor itself, not its arguments, makes the fit exact for the nonlinear
        model (F^2[mu_ref] = F^2[Y] theta holds identically; filtering q and mu first and then
        evaluating Y commutes with F only for a linear system at constant q)."""
        t, lam = self.log.t, self.lam
        A, X, W = reconstruction.regressor_nodes(
            self.model, self.pp, self.rows, t, self.log.q, self.mu_clean, start, end
        )
        _, A2 = reconstruction.filter_cascade(t, A, lam)
        X1, X2 = reconstruction.filter_cascade(t, X, lam)
        _, W2 = reconstruction.filter_cascade(t, W, lam)
        picked = (A2 + lam * (X1 - X2) - W2)[self.keep]
        Y = np.zeros((len(picked), self.desc.n, len(self.rows)))
        Y[:, self.rows, np.arange(len(self.rows))] = picked
        return self.project(Y)

    def reconstruct(self, theta: np.ndarray, delays: np.ndarray) -> None:
        """The filtered regressor again, mu between the samples now with the one-sided derivatives
        of the model theta (with the input delays) instead of the secants."""
        log = self.log
        start, end = reconstruction.model_slopes(
            self.model,
            self.pp,
            theta,
            log.t,
            log.q,
            self.mu_clean,
            *held_commands_at_period_ends(log.t, log.mu_ref, delays),
        )
        self.Y = self._filtered_regressor(start, end)

    def project(self, x: np.ndarray) -> np.ndarray:
        """x without its component along the filters' start-up transient (along the samples)."""
        Q = self._transient
        flat = x.reshape(len(x), -1)
        return (flat - Q @ (Q.T @ flat)).reshape(x.shape)

    def command(self, delay: float) -> np.ndarray:
        """F^2[mu_ref(t - delay)] at the kept samples, every channel (cached per delay)."""
        key = round(delay / self.T0 * 1000)
        if key not in self._commands:
            log = self.log
            self._commands[key] = self.project(
                delayed_held_filter(log.t, log.mu_ref, self.lam, delay)[self.keep]
            )
        return self._commands[key]

    def columns(self, i):
        return [j for j, r in enumerate(self.rows) if r == i]

    def column_rms_of(self, columns) -> np.ndarray:
        """RMS of these regressor columns (each in its own row): the effect of a unit of theta."""
        return np.array([np.sqrt(np.mean(self.Y[:, self.rows[j], j] ** 2)) for j in columns])


def _fit_row(A: np.ndarray, b: np.ndarray, loss: str, scale: float | None = None):
    """Column-scaled least squares of b ~ A x, plain or Huber (IRLS, robust scale from the plain
    fit unless given); returns (x, weights, robust scale, cost)."""
    norm = np.linalg.norm(A, axis=0)
    As = A / norm
    x, *_ = np.linalg.lstsq(As, b, rcond=None)
    w = np.ones(len(b))
    if loss == "huber":
        r = b - As @ x
        if scale is None:
            scale = robust_scale(r)
        for _ in range(50):
            w = huber_weights(r, scale)
            sw = np.sqrt(w)
            x_new, *_ = np.linalg.lstsq(As * sw[:, None], b * sw, rcond=None)
            r = b - As @ x_new
            if np.max(np.abs(x_new - x)) <= 1e-12 * max(1.0, float(np.max(np.abs(x_new)))):
                x = x_new
                break
            x = x_new
        a = np.abs(r) / (HUBER_K * scale) if scale > 0 else np.zeros_like(r)
        cost = float(np.sum(np.where(a <= 1, 0.5 * a**2, a - 0.5)))
    else:
        r = b - As @ x
        cost = float(r @ r)
    return x / norm, w, scale, cost


# Smallest singular value of a row's unit-norm regressor columns, relative to the largest, below
# which the excitation counts as rank-deficient: a combination of parameters seen 1e9 times
# weaker than the best-seen one is below the reconstruction error of the filtered signals (a
# static arm left condition numbers of 4e12 in the platform-driven arm rows, measured).
RANK_TOLERANCE = 1e-9


def _rank_check(problem: _Problem, i: int, cols, log_path: str):
    A = problem.Y[:, i, cols]
    scale = np.linalg.norm(A, axis=0)
    unit = A / np.where(scale > 0, scale, 1)
    if np.any(scale == 0) or np.linalg.matrix_rank(unit, rtol=RANK_TOLERANCE) < len(cols):
        dead = [problem.names[c] for c, s in zip(cols, scale) if s == 0] or [
            problem.names[c] for c in cols
        ]
        raise AmgenInputError(
            f"{log_path}: rank-deficient excitation in row {i} ({problem.desc.velocities[i]}): "
            f"the log does not excite {', '.join(dead[:6])}; excite more channels or longer"
        )


def _lsq(problem: _Problem, log_path: str, delays: np.ndarray):
    theta, std = problem.theta0.copy(), np.zeros_like(problem.theta0)
    identified = np.zeros(len(theta), bool)
    condition, residual, downweighted, weights = {}, {}, {}, {}
    for i in range(problem.desc.n):
        cols = problem.columns(i)
        if not problem.excited[i]:
            continue
        A, b = problem.Y[:, i, cols], problem.command(delays[i])[:, i]
        theta[cols], w, _, _ = _fit_row(A, b, problem.options.loss)
        scale = np.linalg.norm(A, axis=0)
        sw = np.sqrt(w)
        r = b - A @ theta[cols]
        dof = max(float(w.sum()) - len(cols), 1.0)
        Aw = A / scale * sw[:, None]
        cov = (float((sw * r) @ (sw * r)) / dof) * np.linalg.inv(Aw.T @ Aw)
        std[cols] = np.sqrt(np.diag(cov)) / scale
        identified[cols] = True
        condition[i] = float(np.linalg.cond(A / scale))
        residual[i] = float(np.sqrt(np.mean(r**2)))
        downweighted[i] = int(np.sum(w < 1))
        weights[i] = w
    return theta, std, identified, condition, residual, downweighted, weights


def _refined_lsq(problem: _Problem, log_path: str, delays: np.ndarray):
    """:func:`_lsq`, then REFINEMENTS times again with mu between the samples reconstructed by the
    model just fitted (:meth:`_Problem.reconstruct`); returns (the fit, a note). Of these fits the
    one with the smallest simulation error on the identification log is kept (the validation
    metric, the one the delays are chosen by; all simulated in one batch): on noise-free logs
    every pass improves it, on a real log the model's derivatives can be a worse guess than the
    secants (measured on the flight's last 70 %)."""
    from amgen.identification.output_error import simulation_costs
    from amgen.identification.simulation import substep_commands

    passes = [(_lsq(problem, log_path, delays), problem.Y)]
    for _ in range(REFINEMENTS):
        problem.reconstruct(passes[-1][0][0], delays)
        passes.append((_lsq(problem, log_path, delays), problem.Y))
    U = substep_commands(problem.log.t, problem.log.mu_ref, delays)
    costs = simulation_costs(problem, np.array([fitted[0] for fitted, _ in passes]), U)
    best = int(np.argmin(costs)) if np.any(np.isfinite(costs)) else 0
    fitted, problem.Y = passes[best]
    note = "mu between the samples: " + (
        f"the model's cubic per period (refinement {best} of {REFINEMENTS})"
        if best
        else "straight lines (no model-based refinement lowered the simulation error)"
    )
    return fitted, note


def _quasi_newton(problem: _Problem, start: np.ndarray, delays: np.ndarray):
    """BFGS on sum_i ||A_i theta_i - b_i||^2 over all excited rows at once (column-scaled)."""
    active = [j for j, r in enumerate(problem.rows) if problem.excited[r]]
    scale = np.array([np.linalg.norm(problem.Y[:, problem.rows[j], j]) or 1.0 for j in active])
    blocks = [
        (i, [active.index(j) for j in problem.columns(i)], problem.columns(i))
        for i in range(problem.desc.n)
        if problem.excited[i]
    ]
    targets = {i: problem.command(delays[i])[:, i] for i, _, _ in blocks}

    def cost(x):
        value, grad = 0.0, np.zeros_like(x)
        for i, local, cols in blocks:
            A = problem.Y[:, i, cols] / scale[local]
            r = A @ x[local] - targets[i]
            value += r @ r
            grad[local] += 2 * A.T @ r
        return value, grad

    result = minimize(
        cost,
        start[active] * scale,
        jac=True,
        method="BFGS",
        options={"gtol": 1e-10, "maxiter": 20000},
    )
    theta = problem.theta0.copy()
    theta[active] = result.x / scale
    return theta, result


def identify(
    desc: RobotDescription,
    log: Log,
    method: str = DEFAULT_METHOD,
    lam: float | None = None,
    start: np.ndarray | None = None,
    options: Options | None = None,
) -> Identification:
    """Identify theta (and, with ``options.delay == "auto"``, the per-channel delays) from a log."""
    clock = time.perf_counter()
    options = options or Options()
    if method not in METHODS:
        raise AmgenInputError(f"--method: {method!r} is not one of {', '.join(METHODS)}")
    if options.loss not in ("huber", "linear"):
        raise AmgenInputError(f"--loss: {options.loss!r} is not huber or linear")
    if options.delay not in ("auto", "none"):
        raise AmgenInputError(f"--delay: {options.delay!r} is not auto or none")
    if not 0 <= options.max_delay <= 10:
        raise AmgenInputError("--max-delay must be in [0, 10] s")
    if options.drop_placeholder:
        log = drop_placeholder(log)
    problem = _Problem(desc, log, lam, options)
    for i in range(desc.n):
        if problem.excited[i]:
            _rank_check(problem, i, problem.columns(i), log.path)
    delays = np.zeros(desc.n)
    notes = problem.notes
    fitted, reconstructed = _refined_lsq(problem, log.path, delays)
    if options.delay == "auto":
        from amgen.identification.output_error import estimate_delays

        def fit_row(i, d):
            cols = problem.columns(i)
            return cols, _fit_row(problem.Y[:, i, cols], problem.command(d)[:, i], options.loss)[0]

        delays, message = estimate_delays(problem, fitted[0], fit_row)
        notes = notes + [message]
        if np.any(delays):
            fitted, reconstructed = _refined_lsq(problem, log.path, delays)
    notes = notes + [reconstructed]
    theta, std, identified, condition, residual, downweighted, weights = fitted
    if options.loss == "huber":
        notes = notes + [
            "Huber loss: samples down-weighted per row: "
            + ", ".join(f"{desc.velocities[i]} {c}" for i, c in downweighted.items())
        ]
    physical = None
    if method == "quasi-newton":
        start = problem.theta0 if start is None else start
        theta_qn, result = _quasi_newton(problem, start, delays)
        notes = notes + [f"BFGS: {result.nit} iterations, {result.message}"]
        theta = theta_qn
    elif method == "output-error":
        from amgen.identification.output_error import refine

        theta, message = refine(problem, theta, identified, delays)
        notes = notes + [message]
    elif method == "physical":
        physical, theta, message = physical_fit(desc, problem, delays, weights, residual)
        notes = notes + [message]
    if method != "lsq":
        for i in condition:
            cols = problem.columns(i)
            r = problem.command(delays[i])[:, i] - problem.Y[:, i, cols] @ theta[cols]
            residual[i] = float(np.sqrt(np.mean(r**2)))
    column_rms = np.array(
        [np.sqrt(np.mean(problem.Y[:, r, j] ** 2)) for j, r in enumerate(problem.rows)]
    )
    return Identification(
        desc.name,
        method,
        problem.lam,
        problem.names,
        problem.rows,
        theta,
        std,
        identified,
        condition,
        residual,
        column_rms,
        problem.samples,
        time.perf_counter() - clock,
        notes,
        delays,
        options,
        physical,
        downweighted,
    )


def model_from_theta(module, pp, q, mu, theta):
    """(M, C mu, g) of the identified model, straight from theta: Y is linear in mu_dot."""
    n = len(q)
    zero = np.zeros(n)
    g = module.regressor(q, zero, zero, pp) @ theta
    C_mu = module.regressor(q, mu, zero, pp) @ theta - g
    M = np.column_stack([module.regressor(q, zero, np.eye(n)[j], pp) @ theta - g for j in range(n)])
    return M, C_mu, g


# --------------------------------------------------------------------------------------------
# From theta to physical parameters


class _ThetaMap:
    """theta as an affine function of the masses, inertias, Gb and Gd (lengths, g0 and Gp fixed at
    the description's values: the scale theta = c(p) / Gp cannot see). The unknowns are in
    relative units (steps of |default|, or 1 where the default is 0); ``A`` is exact up to
    rounding because theta is linear in them."""

    def __init__(self, desc: RobotDescription):
        self.desc = desc
        self.model = loader.python_module(desc)
        self.base = desc.defaults()
        self.masses = set(desc.mass_parameters())
        self.inertias = set(desc.inertia_parameters())
        self.products = set(desc.product_of_inertia_parameters())  # products of inertia: any sign
        self.unknowns = [
            (p.name, None) for p in desc.parameters if p.name in self.masses | self.inertias
        ]
        self.unknowns += [(g, i) for g in ("Gb", "Gd") for i in range(desc.n)]
        self.reference = np.array(
            [self.base[name] if i is None else self.base[name][i] for name, i in self.unknowns]
        )
        self.units = np.where(self.reference != 0, np.abs(self.reference), 1.0)
        self.theta0 = self.theta_of(self.base)
        eye = np.eye(len(self.unknowns))
        self.A = np.column_stack(
            [self.theta_of(self.values(eye[k])) - self.theta0 for k in range(len(self.unknowns))]
        )

    def values(self, steps) -> dict:
        values = {k: (list(v) if isinstance(v, list) else v) for k, v in self.base.items()}
        for (name, i), step, unit in zip(self.unknowns, steps, self.units):
            if i is None:
                values[name] += step * unit
            else:
                values[name][i] += step * unit
        return values

    def theta_of(self, values) -> np.ndarray:
        return np.asarray(self.model.base_parameters(self.model.prepare(values)), float)

    def bounds(self, gain_ranges: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Masses > 0 (1e-6 kg), inertias and gains >= 0; with ``gain_ranges`` also Gb_i and Gd_i
        at most GAIN_RANGE Gp_i (a velocity loop whose damping exceeds that would follow less than
        1 % of its command, its acceleration gain a time constant above GAIN_RANGE s)."""
        floor = np.array([1e-6 if name in self.masses else 0.0 for name, _ in self.unknowns])
        ceiling = np.array(
            [
                GAIN_RANGE * self.base["Gp"][i] if i is not None and gain_ranges else np.inf
                for name, i in self.unknowns
            ]
        )
        lower = (floor - self.reference) / self.units
        lower[[name in self.products for name, _ in self.unknowns]] = -np.inf
        return lower, (ceiling - self.reference) / self.units


GAIN_RANGE = 100.0


def physical_parameters(desc: RobotDescription, result: Identification) -> tuple[dict, float]:
    """Masses, inertias, Gb, Gd that reproduce theta best, with the lengths, gravity and Gp (the
    scale
    that theta = c(p) / Gp cannot see) fixed at the description's values. theta is linear in these
    unknowns. Each theta is weighted by its effect on mu_ref (its regressor column's RMS), masses
    are
    kept > 0 and inertias and gains >= 0 (bounded least squares), and directions theta does not
    determine stay at the defaults (a small Tikhonov term in relative units). Returns (values, the
    RMS mismatch in mu_ref units, m/s or rad/s, of the model with these values against theta)."""
    tm = _ThetaMap(desc)
    if result.physical is not None:
        values = result.physical
    else:
        w = np.where(result.identified, result.column_rms, 0.0)
        lower, _ = tm.bounds()
        ridge = 1e-6 * max(float(np.max(np.abs(tm.A * w[:, None]))), 1e-300)
        system = np.vstack([tm.A * w[:, None], ridge * np.eye(len(tm.unknowns))])
        target = np.concatenate([(result.theta - tm.theta0) * w, np.zeros(len(tm.unknowns))])
        values = tm.values(lsq_linear(system, target, bounds=(lower, np.inf)).x)
    w = np.where(result.identified, result.column_rms, 0.0)
    mismatch = (tm.theta_of(values) - result.theta) * w
    return values, float(np.sqrt(np.mean(mismatch[result.identified] ** 2)))


def physical_fit(desc: RobotDescription, problem: _Problem, delays, weights: dict, residual: dict):
    """Method ``physical``: the masses, inertias, Gb and Gd themselves, by bounded least squares
    on the equation error of every excited row at once (masses > 0, inertias >= 0, gains in
    [0, GAIN_RANGE Gp]); each row weighted by the inverse of its lsq residual (rows in m/s and
    rad/s, with different noise) and by its Huber weights. theta follows from the values, so the
    parameter file's [parameters] reproduce the identified model exactly (``simulate --params``).
    Returns (values, theta, note)."""
    tm = _ThetaMap(desc)
    blocks, targets = [], []
    for i in range(desc.n):
        if not problem.excited[i]:
            continue
        sw = np.sqrt(weights[i]) / max(residual[i], 1e-12)
        Yi = problem.Y[:, i, :]
        blocks.append((Yi @ tm.A) * sw[:, None])
        targets.append((problem.command(delays[i])[:, i] - Yi @ tm.theta0) * sw)
    system, target = np.vstack(blocks), np.concatenate(targets)
    norm = np.linalg.norm(system, axis=0)
    ridge = 1e-6 * max(float(np.max(norm)), 1e-300)
    lower, upper = tm.bounds(gain_ranges=True)
    solution = lsq_linear(
        np.vstack([system, ridge * np.eye(len(tm.unknowns))]),
        np.concatenate([target, np.zeros(len(tm.unknowns))]),
        bounds=(lower, upper),
    )
    values = tm.values(solution.x)
    active = [
        f"{name}" + ("" if i is None else f"[{i}]")
        for (name, i), a in zip(tm.unknowns, solution.active_mask)
        if a != 0
    ]
    note = (
        f"physical: bounded least squares of {len(tm.unknowns)} masses, inertias and gains; "
        f"at a bound: {', '.join(active) if active else 'none'}"
    )
    return values, tm.theta_of(values), note


def write_parameters(
    path: Path,
    desc: RobotDescription,
    result: Identification,
    log_path: str,
    values: dict,
    mismatch: float,
    baseline,
) -> None:
    """PARAMS.toml: [identification], [model], [theta], [theta_std], [baseline], [parameters]; and
    PARAMS.h, a C
    initializer of the generated parameter struct."""

    def number(v):
        if not math.isfinite(float(v)):
            raise AmgenInputError(
                f"{path}: refusing to write a non-finite value ({v}): the log "
                "does not determine the parameters; nothing written"
            )
        return repr(float(v))

    lines = [
        f"# Identified by `amgen identify` from {log_path}; robot {desc.name}.",
        "# [parameters] is what `amgen simulate --params`, `amgen eval --params` and the "
        "generated C",
        "# (PARAMS.h beside this file) take; [theta] are the base parameters themselves.",
        "",
        "[identification]",
        f'robot = "{desc.name}"',
        f'method = "{result.method}"',
        f"lambda = {number(result.lam)}",
        f"samples = {result.samples}",
        f"seconds = {number(result.seconds)}",
        f"theta_mismatch_of_parameters = {number(mismatch)}",
        "notes = [" + ", ".join(json.dumps(n) for n in result.notes) + "]",
        "condition = { "
        + ", ".join(f"row{i} = {number(c)}" for i, c in result.condition.items())
        + " }",
    ]
    options = result.options or Options()
    delay = result.delay if result.delay is not None else np.zeros(desc.n)
    lines += [
        "",
        "# model structure: channel i responds to mu_ref_i(t - delay_i), delay in s;",
        "# amgen validate applies it to the model, simulate/excite --params to the plant",
        "[model]",
        "delay = [" + ", ".join(number(d) for d in delay) + "]",
        f'delay_estimation = "{options.delay}"',
        f"max_delay = {number(options.max_delay)}",
        f'loss = "{options.loss}"',
        f"drop_placeholder = {str(options.drop_placeholder).lower()}",
    ]
    if result.downweighted:
        lines.append(
            "huber_downweighted = { "
            + ", ".join(f"row{i} = {c}" for i, c in result.downweighted.items())
            + " }"
        )
    lines += ["", "[theta]"]
    lines += [
        f"{name} = {number(v)}" + ("" if ok else "  # not identified: description value")
        for name, v, ok in zip(result.names, result.theta, result.identified)
    ]
    lines += ["", "[theta_std]"] + [
        f"{name} = {number(s)}" for name, s in zip(result.names, result.std)
    ]
    lines += [
        "",
        "# first-order baseline per channel, mu(k+1) = a mu(k) + b mu_ref(k), for validation",
        "[baseline]",
        "a = [" + ", ".join(number(a) for a, _ in baseline) + "]",
        "b = [" + ", ".join(number(b) for _, b in baseline) + "]",
    ]
    lines += [
        "",
        "# masses, inertias, Gb, Gd fitted to theta; lengths, g0 and Gp as in the description",
        "[parameters]",
    ]
    for p in desc.parameters:
        v = values[p.name]
        lines.append(
            f"{p.name} = "
            + ("[" + ", ".join(number(x) for x in v) + "]" if p.is_vector else number(v))
        )
    initializer = ", ".join(
        "{ " + ", ".join(f"AM_REAL({number(x)})" for x in values[p.name]) + " }"
        if p.is_vector
        else f"AM_REAL({number(values[p.name])})"
        for p in desc.parameters
    )
    header = (
        f"/* Identified parameters of robot {desc.name} (amgen identify, {result.method}), see "
        f"{path.name}. */\n"
        f"#define AM_{desc.name.upper()}_IDENTIFIED_PARAMS {{ {initializer} }}\n"
    )
    atomic.write_text(path, "\n".join(lines) + "\n")
    atomic.write_text(path.with_suffix(".h"), header)


def identify_file(
    desc: RobotDescription,
    log_path: str | Path,
    method: str = DEFAULT_METHOD,
    lam: float | None = None,
    fraction: float | None = None,
    start: float = 0.0,
    options: Options | None = None,
) -> tuple[Identification, Log]:
    """:func:`identify` on the part of a log file from ``start`` (a fraction of its samples) over
    ``fraction`` of them (default: the rest), after a placeholder first sample is dropped."""
    options = options or Options()
    log = read_log(log_path, desc.n)
    if options.drop_placeholder:
        log = drop_placeholder(log)
    fraction = 1.0 - start if fraction is None else fraction
    if not 0 <= start < 1:
        raise AmgenInputError("--start must be in [0, 1)")
    if not 0 < fraction <= 1 - start + 1e-9:
        raise AmgenInputError("--fraction must be in (0, 1 - start]")
    log = log.slice(round(start * len(log.t)), round(min(start + fraction, 1.0) * len(log.t)))
    check_informative(log)  # nothing excited: an error, not 0 parameters and NaN in the file
    if lam is not None and not lam > 0:
        raise AmgenInputError("--lambda must be > 0")
    return identify(desc, log, method, lam, options=options), log


def write_identification(
    out: Path, desc: RobotDescription, result: Identification, log: Log
) -> float:
    """PARAMS.toml and PARAMS.h with the physical parameters and the baseline; returns the RMS
    mismatch of the physical parameters against theta."""
    values, mismatch = physical_parameters(desc, result)
    write_parameters(out, desc, result, log.path, values, mismatch, fit_baseline(log))
    return mismatch


def summary_lines(
    desc: RobotDescription, result: Identification, mismatch: float, out: Path
) -> list[str]:
    lines = [
        f"{desc.name}: {len(result.theta)} base parameters ({int(result.identified.sum())} "
        f"identified) from {result.samples} samples, {result.method}, lambda "
        f"{result.lam:.3g} rad/s, {result.seconds:.3f} s"
    ]
    lines += [f"  note: {note}" for note in result.notes]
    lines.append(
        "  condition numbers (column-scaled): "
        + ", ".join(f"{desc.velocities[i]} {c:.3g}" for i, c in result.condition.items())
    )
    lines.append(
        f"  physical parameters reproduce theta to {mismatch:.2e} (mu_ref units) -> "
        f"{out}, {out.with_suffix('.h')}"
    )
    return lines
