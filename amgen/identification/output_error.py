"""Output-error refinement (method ``output-error``): theta that minimizes the simulation error,
the quantity ``amgen validate`` scores, started from the equation-error (lsq) solution.

The model is simulated open loop along the log exactly as validation does
(:mod:`amgen.identification.simulation`, the delays fixed at their lsq estimates), and
``scipy.optimize.least_squares`` (trust region reflective) minimizes the Huber loss (or plain
squares with ``--loss linear``) of the residuals ``(mu_hat_c - mu_c) / spread_c`` over every sample
and channel: with ``spread_c = ||mu_c - mean(mu_c)|| / sqrt(N)`` the sum of squares is
``N sum_c (1 - fit_c / 100)^2``, the validation metric. Its Jacobian is by forward differences,
all columns simulated at once in a batch. Parameters are scaled by their regressor column's RMS
(the effect of theta on mu_ref), so every step is in the same units. A candidate whose simulation
diverges or whose M is singular gets a large residual and is rejected by the trust region.

Equation error weights the fit by the acceleration content of the signals; output error weights
it by what the model will be used for, the prediction of mu over seconds: slow modes (the
platform's drift under the hover offset, a small pole of a horizontal channel) that equation
error fits loosely dominate the simulation error and are fitted here.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from amgen import progress
from amgen.identification.simulation import Tensors, simulate, substep_commands
from amgen.identification.structure import HUBER_K, robust_scale

MAX_JACOBIANS = 30
PENALTY = 1e3  # residual of a diverged simulation, in spreads
BATCH_BUDGET = 2e7  # floats per batched contraction


def simulation_costs(problem, thetas: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Per theta (rows of ``thetas``; ``U`` the substep commands, one set or one per theta) the
    sum over the channels of the squared simulation error on the identification log relative to
    each channel's spread (the validation metric's); inf where the simulation diverges or M is
    singular."""
    target = problem.mu_clean
    if problem.tensors is None:
        problem.tensors = Tensors(problem.model, problem.pp, problem.log.q)
    spread = np.sqrt(np.mean((target - target.mean(axis=0)) ** 2, axis=0))
    channels = np.flatnonzero(spread > 0)
    with np.errstate(all="ignore"):
        mu_hat, ok = simulate(problem.tensors, thetas, problem.log.t, U, target[0])
    r = (mu_hat[:, :, channels] - target[None, :, channels]) / spread[channels]
    return np.where(ok, np.sum(r**2, axis=(1, 2)), np.inf)


def estimate_delays(problem, theta: np.ndarray, fit_row) -> tuple[np.ndarray, str]:
    """Per-channel input delays by the simulation error on the identification log.

    Equation error cannot tell a dead time from a first-order lag: for slow excitation both shift
    the response alike, and its cost keeps falling as the delay grows until the fitted inertia
    reaches zero or turns negative (an unstable model; measured on the real flight). The
    simulation error can: a step command shows the dead time as a flat start, the lag as a
    rounded one. Each candidate delay of a channel gets its lsq refit (``fit_row(i, d)``: the
    columns of row i and their values refitted at delay d; the other rows from ``theta``, at
    their current delays) and is scored by the sum over channels of the squared simulation error
    relative to each channel's spread (the validation metric's); candidates whose simulation
    diverges or whose M is singular are rejected. Three rounds, every channel's candidates in one
    batch per round (the other channels at their current delay): whole periods up to
    ``max_delay``; then steps of 2 T0 / DELAY_STEPS within one period of the best; then the
    neighbours T0 / DELAY_STEPS on either side."""
    from amgen.identification.structure import DELAY_STEPS, delay_grid

    log, n, T0 = problem.log, problem.desc.n, problem.T0
    excited = [i for i in range(n) if problem.excited[i]]
    delays = np.zeros(n)
    grid = delay_grid(T0, problem.options.max_delay)
    step = T0 / DELAY_STEPS
    rows = {}

    def row(i, d):
        key = (i, int(round(d / step)))
        if key not in rows:
            rows[key] = fit_row(i, d)
        return rows[key]

    def current_theta():
        out = theta.copy()
        for i in excited:
            cols, x = row(i, delays[i])
            out[cols] = x
        return out

    def round_of(candidates: dict):
        """candidates: channel -> delays; every channel's best, the others held."""
        base = current_theta()
        trials, thetas, Us = [], [], []
        for i, ds in candidates.items():
            for d in ds:
                trial = delays.copy()
                trial[i] = d
                th = base.copy()
                cols, x = row(i, d)
                th[cols] = x
                trials.append((i, d))
                thetas.append(th)
                Us.append(substep_commands(log.t, log.mu_ref, trial))
        cost = simulation_costs(problem, np.array(thetas), np.array(Us))
        best = {}
        for (i, d), c in zip(trials, cost):
            if np.isfinite(c) and (i not in best or c < best[i][1]):
                best[i] = (d, c)
        for i, (d, _) in best.items():
            delays[i] = d

    def within(center, radius, stride):
        def on_stride(offset):
            return abs(round(offset / (stride * step)) * stride * step - offset) < 1e-9

        return [d for d in grid if abs(d - center) <= radius + 1e-9 and on_stride(d - center)]

    round_of({i: [d for d in grid if abs(d / T0 - round(d / T0)) < 1e-9] for i in excited})
    round_of({i: within(delays[i], T0 - step, 2) for i in excited})
    round_of({i: within(delays[i], step, 1) for i in excited})
    return delays, "input delay by simulation error (s): " + ", ".join(
        f"{problem.desc.velocities[i]} {d:.3g}" for i, d in enumerate(delays)
    )


def refine(problem, theta: np.ndarray, identified: np.ndarray, delays) -> tuple[np.ndarray, str]:
    log = problem.log
    target = problem.mu_clean
    tensors = Tensors(problem.model, problem.pp, log.q)
    U = substep_commands(log.t, log.mu_ref, delays)
    spread = np.sqrt(np.mean((target - target.mean(axis=0)) ** 2, axis=0))
    channels = np.flatnonzero(spread > 0)
    active = np.flatnonzero(identified)
    scale = np.where(problem.column_rms_of(active) > 0, problem.column_rms_of(active), 1.0)
    x0 = theta[active] * scale
    N, n = target.shape
    batch = max(1, int(BATCH_BUDGET / max(N * n * len(tensors.I), 1)))

    def thetas_of(X):
        out = np.repeat(theta[None, :], len(X), axis=0)
        out[:, active] = X / scale
        return out

    def residuals_batch(X):
        res = np.empty((len(X), N * len(channels)))
        for s in range(0, len(X), batch):
            with np.errstate(all="ignore"):
                mu_hat, ok = simulate(tensors, thetas_of(X[s : s + batch]), log.t, U, target[0])
            r = (mu_hat[:, :, channels] - target[None, :, channels]) / spread[channels]
            r[~ok] = PENALTY
            res[s : s + batch] = r.reshape(len(r), -1)
        return res

    def fun(x):
        return residuals_batch(x[None, :])[0]

    def jac(x):
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        X = x[None, :] + np.diag(h)
        f0 = fun(x)
        return ((residuals_batch(X) - f0[None, :]) / h[:, None]).T

    r0 = fun(x0)
    loss = problem.options.loss
    f_scale = 1.0
    if loss == "huber":
        f_scale = max(HUBER_K * robust_scale(r0), 1e-6)
    with progress.bar(MAX_JACOBIANS, "identify: output-error", "evaluation") as bar:

        def counted(x):  # one step of the bar per evaluation of least_squares (<= max_nfev)
            bar.update(1)
            return fun(x)

        result = least_squares(
            counted,
            x0,
            jac=jac,
            method="trf",
            loss=loss,
            f_scale=f_scale,
            max_nfev=MAX_JACOBIANS,
            xtol=1e-8,
            ftol=1e-8,
            gtol=1e-8,
        )
    before, after = _fit(r0, N, len(channels)), _fit(result.fun, N, len(channels))
    if not after >= before:  # never worse than the start on the fitted log's own metric
        return theta, f"output-error: no improvement on the lsq start ({before:.1f} %); lsq kept"
    out = theta.copy()
    out[active] = result.x / scale
    return out, (
        f"output-error: {result.nfev} evaluations, mean fit on the identification log "
        f"{before:.1f} % (lsq) -> {after:.1f} %"
    )


def _fit(r: np.ndarray, N: int, channels: int) -> float:
    """Mean fit % over the channels from the residual vector (spread-normalized)."""
    r = r.reshape(N, channels)
    return float(np.mean(100 * (1 - np.sqrt(np.mean(r**2, axis=0)))))
