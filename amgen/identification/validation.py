"""Validation of an identified model on a log (Figs. 8-9).

Validation drives the identified model open loop with the logged commands, along the logged arm
configuration q(t): ``mu_hat_dot = M(q)^-1 (mu_ref - C(q, mu_hat) mu_hat - g(q))``, and reports per
channel the fit ``100 (1 - ||mu - mu_hat|| / ||mu - mean(mu)||)`` %, next to a first-order baseline
per channel, ``mu(k+1) = a mu(k) + b mu_ref(k)``, fitted by least squares on the identification log.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from amgen import atomic
from amgen.errors import AmgenInputError
from amgen.identification.baseline import simulate_baseline
from amgen.identification.fit import model_from_theta
from amgen.logs import Log, read_log
from amgen.model.description import RobotDescription
from amgen.model.parameter_file import load_parameter_file, read_parameter_file
from amgen.runtime import loader


def predict(desc: RobotDescription, values: dict, log: Log, theta=None, substeps: int = 10) -> np.ndarray:
    """mu_hat(t_k) of the model, driven by the logged mu_ref along the logged q: with ``theta`` the
    identified model itself (M, C mu, g from mu_ref = Y theta), else the physical ``values``."""
    model = loader.python_module(desc)
    pp = model.prepare(values)

    def terms(q, m):
        if theta is not None:
            return model_from_theta(model, pp, q, m, theta)
        return model.mass_matrix(q, pp), model.coriolis_mu(q, m, pp), model.gravity(q, pp)

    mu = log.mu[0].copy()
    out = [mu.copy()]
    for k in range(len(log.t) - 1):
        h = (log.t[k + 1] - log.t[k]) / substeps
        q = log.q[k]
        for _ in range(substeps):  # RK4 in mu with q held over the period
            def f(m, q=q, k=k):
                M, C_mu, g = terms(q, m)
                return np.linalg.solve(M, log.mu_ref[k] - C_mu - g)
            k1 = f(mu)
            k2 = f(mu + h / 2 * k1)
            k3 = f(mu + h / 2 * k2)
            k4 = f(mu + h * k3)
            mu = mu + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(mu.copy())
    return np.array(out)


def fit_percent(real: np.ndarray, model: np.ndarray) -> np.ndarray:
    spread = np.linalg.norm(real - real.mean(axis=0), axis=0)
    err = np.linalg.norm(real - model, axis=0)
    return np.where(spread > 0, 100 * (1 - err / np.where(spread > 0, spread, 1)), math.nan)


def plot_validation(path: Path, desc: RobotDescription, log: Log, model: np.ndarray, baseline: np.ndarray, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = desc.n
    fig, axes = plt.subplots((n + 1) // 2, 2, figsize=(12, 2.2 * ((n + 1) // 2)), sharex=True)
    for c, ax in enumerate(axes.flat):
        if c >= n:
            ax.axis("off")
            continue
        ax.plot(log.t, log.mu_ref[:, c], color="0.7", lw=1, label="excitation (mu_ref)")
        ax.plot(log.t, log.mu[:, c], "k", lw=1, label="real")
        ax.plot(log.t, model[:, c], "r--", lw=1, label="model")
        ax.plot(log.t, baseline[:, c], "b:", lw=1, label="first-order baseline")
        ax.set_ylabel(desc.velocities[c])
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    atomic.save_figure(fig, path, dpi=100)
    plt.close(fig)


def validate(desc: RobotDescription, params: str | Path, log_path: str | Path, start: float,
             out: Path) -> dict:
    """``amgen validate``: the fit % of the identified model (its theta, or its physical
    parameters) and of the first-order baseline stored with it, on the log from ``start`` (a
    fraction) on; writes ``out/validation.json`` and ``out/validation.png``; returns the report."""
    values = load_parameter_file(params, desc)
    data = read_parameter_file(params)
    log = read_log(log_path, desc.n)
    if not 0 <= start < 1:
        raise AmgenInputError("--start must be in [0, 1)")
    log = log.slice(round(start * len(log.t)), len(log.t))
    theta = _theta(desc, data.get("theta"), params)
    model = predict(desc, values, log, theta)
    baseline = data.get("baseline")
    base = simulate_baseline(log, list(zip(baseline["a"], baseline["b"]))) if baseline else None
    fits = fit_percent(log.mu, model)
    base_fits = fit_percent(log.mu, base) if base is not None else [math.nan] * desc.n
    out.mkdir(parents=True, exist_ok=True)
    report = {"log": log.path, "params": str(params), "channels": list(desc.velocities),
              "model_fit_percent": _finite_or_null(fits),
              "baseline_fit_percent": _finite_or_null(base_fits)}
    # null: no fit (no baseline, or a constant channel)
    atomic.write_json(out / "validation.json", report)
    plot_validation(out / "validation.png", desc, log, model,
                    base if base is not None else model * math.nan,
                    f"{desc.name}: validation on {Path(log.path).name}")
    return report


def _theta(desc: RobotDescription, table, params) -> list[float] | None:
    if table is None:
        return None
    names = loader.python_module(desc).THETA_NAMES
    missing = [n for n in names if n not in table]
    if missing:
        raise AmgenInputError(f"{params}: theta.{missing[0]}: missing (the file is not for robot "
                              f"{desc.name}?)")
    return [float(table[n]) for n in names]


def _finite_or_null(values) -> list:
    return [float(v) if math.isfinite(float(v)) else None for v in values]


def report_table(report: dict) -> list[str]:
    lines = [f"{'channel':10} {'model fit %':>12} {'baseline fit %':>15}"]
    for name, a, b in zip(report["channels"], report["model_fit_percent"],
                          report["baseline_fit_percent"]):
        a, b = ("-" if a is None else f"{a:.1f}"), ("-" if b is None else f"{b:.1f}")
        lines.append(f"{name:10} {a:>12} {b:>15}")
    return lines
