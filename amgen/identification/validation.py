"""Validation of an identified model on a log (Figs. 8-9).

Validation drives the identified model open loop with the logged commands (delayed by the
identified input delay), along the logged arm configuration q(t):
``mu_hat_dot = M(q)^-1 (mu_ref(t - d) - C(q, mu_hat) mu_hat - g(q))``, and reports per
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
from amgen.identification.simulation import Tensors, simulate, substep_commands
from amgen.identification.structure import drop_placeholder
from amgen.logs import MIN_SAMPLES, Log, read_log
from amgen.model.description import RobotDescription
from amgen.model.parameter_file import load_delay, load_parameter_file, read_parameter_file
from amgen.runtime import loader


def predict(desc: RobotDescription, values: dict, log: Log, theta=None, delay=None) -> np.ndarray:
    """mu_hat(t_k) of the model, driven by the logged mu_ref (delayed by ``delay``, s per channel)
    along the logged q: with ``theta`` the identified model itself (M, C mu, g from
    mu_ref = Y theta), else the physical ``values`` (through their theta: Y theta(p) is the
    model of p exactly, checked by ``amgen verify``). See :mod:`amgen.identification.simulation`."""
    model = loader.python_module(desc)
    pp = model.prepare(values)
    if theta is None:
        theta = model.base_parameters(pp)
    delay = np.zeros(desc.n) if delay is None else np.asarray(delay, float)
    tensors = Tensors(model, pp, log.q)
    U = substep_commands(log.t, log.mu_ref, delay)
    with np.errstate(all="ignore"):
        mu, ok = simulate(tensors, np.asarray(theta, float)[None, :], log.t, U, log.mu[0])
    if not ok[0]:
        raise AmgenInputError(f"{log.path}: the model diverges (or its M is singular) on this log")
    return mu[0]


def fit_percent(real: np.ndarray, model: np.ndarray) -> np.ndarray:
    spread = np.linalg.norm(real - real.mean(axis=0), axis=0)
    err = np.linalg.norm(real - model, axis=0)
    return np.where(spread > 0, 100 * (1 - err / np.where(spread > 0, spread, 1)), math.nan)


def plot_validation(
    path: Path,
    desc: RobotDescription,
    log: Log,
    model: np.ndarray,
    baseline: np.ndarray,
    title: str,
):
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


def _finite(values) -> list:
    """Numbers for JSON: NaN (a channel that does not move) as null."""
    return [float(v) if math.isfinite(v) else None for v in values]


def _mean(values) -> float | None:
    good = [v for v in values if v is not None]
    return float(np.mean(good)) if good else None


def validate_log(
    desc: RobotDescription,
    params,
    values: dict,
    theta,
    delay,
    baseline,
    log_path,
    start: float,
    stop: float,
):
    """One log's report: fit % per channel of the model and of the stored baseline, on the log's
    part from ``start`` to ``stop`` (fractions, after a placeholder first sample is dropped);
    returns (report, a function that plots it into a file)."""
    log = drop_placeholder(read_log(log_path, desc.n))
    if not 0 <= start < stop <= 1:
        raise AmgenInputError("--start and --stop must satisfy 0 <= start < stop <= 1")
    log = log.slice(round(start * len(log.t)), round(stop * len(log.t)))
    if len(log.t) < MIN_SAMPLES:
        raise AmgenInputError(
            f"{log_path}: {len(log.t)} samples in the validated part; at least {MIN_SAMPLES} needed"
        )
    model = predict(desc, values, log, theta, delay)
    base = simulate_baseline(log, baseline) if baseline else None
    fits = fit_percent(log.mu, model)
    base_fits = fit_percent(log.mu, base) if base is not None else [math.nan] * desc.n

    def plot(path):
        plot_validation(
            path,
            desc,
            log,
            model,
            base if base is not None else model * math.nan,
            f"{desc.name}: validation on {Path(log.path).name}",
        )

    report = {
        "log": log.path,
        "samples": len(log.t),
        "model_fit_percent": _finite(fits),
        "baseline_fit_percent": _finite(base_fits),
        "notes": list(log.notes),
    }
    report["model_mean_fit_percent"] = _mean(report["model_fit_percent"])
    report["baseline_mean_fit_percent"] = _mean(report["baseline_fit_percent"])
    return report, plot


def validate(
    desc: RobotDescription,
    params: str | Path,
    log_paths,
    start: float,
    out: Path,
    stop: float = 1.0,
) -> dict:
    """``amgen validate``: the fit % of the identified model (its theta, or its physical
    parameters, with its input delay) and of the first-order baseline stored with it (fitted on
    the identification log) on each log from ``start`` to ``stop`` (fractions); writes
    ``out/validation.json`` and one figure per log (``validation.png``, ``validation_2.png``, ...)
    and returns the report: per channel the mean over the logs (``model_fit_percent``,
    ``baseline_fit_percent``) and each log's own (``logs``)."""
    if isinstance(log_paths, (str, Path)):
        log_paths = [log_paths]
    values = load_parameter_file(params, desc)
    data = read_parameter_file(params)
    delay = load_delay(params, desc)
    theta = _theta(desc, data.get("theta"), params)
    baseline = data.get("baseline")
    baseline = list(zip(baseline["a"], baseline["b"])) if baseline else None
    results = [
        validate_log(desc, params, values, theta, delay, baseline, path, start, stop)
        for path in log_paths
    ]  # every log read and checked before anything is written
    reports = [r for r, _ in results]
    out.mkdir(parents=True, exist_ok=True)
    figures = []
    for i, (_, plot) in enumerate(results):
        figure = out / ("validation.png" if i == 0 else f"validation_{i + 1}.png")
        plot(figure)
        figures.append(str(figure))
    report = {
        "params": str(params),
        "channels": list(desc.velocities),
        "delay": delay,
        "start": start,
        "stop": stop,
    }
    for key in ("model_fit_percent", "baseline_fit_percent"):
        report[key] = [_mean([r[key][c] for r in reports]) for c in range(desc.n)]
    report["model_mean_fit_percent"] = _mean(report["model_fit_percent"])
    report["baseline_mean_fit_percent"] = _mean(report["baseline_fit_percent"])
    if len(reports) == 1:
        report["log"] = reports[0]["log"]
    for r, figure in zip(reports, figures):
        r["figure"] = figure
    report["logs"] = reports
    atomic.write_json(out / "validation.json", report)
    return report


def _theta(desc: RobotDescription, table, params) -> list[float] | None:
    if table is None:
        return None
    names = loader.python_module(desc).THETA_NAMES
    missing = [n for n in names if n not in table]
    if missing:
        raise AmgenInputError(
            f"{params}: theta.{missing[0]}: missing (the file is not for robot {desc.name}?)"
        )
    return [float(table[n]) for n in names]


def _cell(v) -> str:
    return f"{v:.1f}" if v is not None else "-"


def report_table(report: dict) -> list[str]:
    """A table per log (model, baseline, difference per channel and their mean over the channels)
    and, for several logs, the mean over the logs."""
    lines = []
    tables = [(r["log"], r) for r in report["logs"]]
    if len(tables) > 1:
        tables.append((f"mean over {len(tables)} logs", report))
    for title, r in tables:
        lines += [
            f"{title}:",
            f"  {'channel':10} {'model fit %':>12} {'baseline fit %':>15} {'difference':>11}",
        ]
        rows = list(zip(report["channels"], r["model_fit_percent"], r["baseline_fit_percent"]))
        rows.append(("mean", r["model_mean_fit_percent"], r["baseline_mean_fit_percent"]))
        for name, a, b in rows:
            diff = a - b if a is not None and b is not None else None
            lines.append(f"  {name:10} {_cell(a):>12} {_cell(b):>15} {_cell(diff):>11}")
    return lines
