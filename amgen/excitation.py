"""Excitation logs from the plant simulator (``amgen excite``) and model validation (Figs. 8-9).

Excitation references, seeded, within the velocity limits: on every channel a sum of four
sinusoids (random frequencies and phases) plus, or instead, steps of random amplitude held for
random times. ``kind``: ``ident`` (both, for identification), ``smooth`` (sinusoids only) and
``steps`` (steps only), the two validation signals of the paper's Figs. 8 and 9. The plant is the
generated C plant (eq. 49, RK4); the log has the simulator's format (t, q, mu, mu_ref), optionally
with sensor noise and the joint-rate quantisation seen on real servos.

Validation drives the identified model open loop with the logged commands, along the logged arm
configuration q(t): ``mu_hat_dot = M(q)^-1 (mu_ref - C(q, mu_hat) mu_hat - g(q))``, and reports per
channel the fit ``100 (1 - ||mu - mu_hat|| / ||mu - mean(mu)||)`` %, next to a first-order baseline
per channel, ``mu(k+1) = a mu(k) + b mu_ref(k)``, fitted by least squares on the identification log.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .description import RobotDescription
from .errors import AmgenInputError
from .identify import Log
from .scenario import default_limits

AMPLITUDES = (1.0, 1.0, 0.5, 0.5)  # v_f, v_l [m/s], v_e [m/s], omega [rad/s]; joints: 1.2 rad/s
JOINT_AMPLITUDE = 1.2
KINDS = ("ident", "smooth", "steps")


def excitation(n: int, duration: float, T0: float, kind: str = "ident", seed: int = 0) -> np.ndarray:
    """mu_ref(t_k) for k = 0 .. duration / T0 (rows), within the default limits."""
    if kind not in KINDS:
        raise AmgenInputError(f"--kind: {kind!r} is not one of {', '.join(KINDS)}")
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration / T0)) + 1) * T0
    amplitude = np.array(AMPLITUDES + (JOINT_AMPLITUDE,) * (n - 4))
    u = np.zeros((len(t), n))
    for c in range(n):
        if kind in ("ident", "smooth"):
            low, high = (0.03, 0.3) if c < 4 else (0.1, 0.8)
            for f, phase in zip(rng.uniform(low, high, 4), rng.uniform(0, 2 * np.pi, 4)):
                u[:, c] += 0.25 * np.sin(2 * np.pi * f * t + phase)
        if kind in ("ident", "steps"):
            level, k = 0.0, 0
            while k < len(t):
                hold = int(rng.uniform(2.0, 6.0) / T0)
                level = rng.uniform(-1, 1) * (0.5 if kind == "ident" else 1.0)
                u[k:k + hold, c] += level
                k += hold
    lower, upper = default_limits(n)
    return t, np.clip(u * amplitude, lower, upper)


def record(desc: RobotDescription, t: np.ndarray, mu_ref: np.ndarray, values: dict, substeps: int = 10,
           noise: bool = False, seed: int = 0) -> Log:
    """The plant's response to mu_ref (held over each period), from rest at the origin."""
    from .simulate import CLoop

    loop = CLoop(desc, _plant_only(desc, float(t[1] - t[0]), substeps), values, values)
    q, mu = np.zeros(desc.n), np.zeros(desc.n)
    qs, mus = [], []
    for k in range(len(t)):
        qs.append(q.copy())
        mus.append(mu.copy())
        if k + 1 < len(t):
            q, mu = loop.plant(q, mu, mu_ref[k], np.zeros(desc.n))
    qs, mus = np.array(qs), np.array(mus)
    if noise:
        from .simulate import Disturbances

        d = Disturbances.realistic(desc.n, ("noise",), seed)
        rng = np.random.default_rng(seed + 1)
        qs = qs + rng.standard_normal(qs.shape) * np.array(d.noise_q)
        mus = mus + rng.standard_normal(mus.shape) * np.array(d.noise_mu)
        mus[:, 4:] = np.round(mus[:, 4:] / 0.048) * 0.048  # servo velocity quantisation
    return Log("simulated", t, qs, mus, mu_ref)


def _plant_only(desc, T0, substeps):
    """The settings CLoop needs when only its plant is used (the controller gains are unused)."""
    from types import SimpleNamespace

    n = desc.n
    lower, upper = default_limits(n)
    return SimpleNamespace(Gamma=(1.0,) * 4, sigma=(1.0,) * 4, K2=(0.0,) * n, q_d=(0.0,) * (n - 4), damping=0.0,
                           Omega=(0.5,) * n, sigma_mu=(1.0,) * n, T0=T0, substeps=substeps, current_error=False,
                           lower=lower, upper=upper)


def write_log(log: Log, path: Path) -> None:
    n = log.q.shape[1]
    header = ["t"] + [f"{p}{i}" for p in ("q", "mu", "mu_ref") for i in range(n)]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for k in range(len(log.t)):
            writer.writerow([repr(float(v)) for v in np.concatenate([[log.t[k]], log.q[k], log.mu[k], log.mu_ref[k]])])
    tmp.replace(path)


# --------------------------------------------------------------------------------------------
# Validation


def predict(desc: RobotDescription, values: dict, log: Log, theta=None, substeps: int = 10) -> np.ndarray:
    """mu_hat(t_k) of the model, driven by the logged mu_ref along the logged q: with ``theta`` the
    identified model itself (M, C mu, g from mu_ref = Y theta), else the physical ``values``."""
    from . import build
    from .identify import model_from_theta

    model = build.python_module(desc, f"am_{desc.name}")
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
            def f(m):
                M, C_mu, g = terms(q, m)
                return np.linalg.solve(M, log.mu_ref[k] - C_mu - g)
            k1 = f(mu)
            k2 = f(mu + h / 2 * k1)
            k3 = f(mu + h / 2 * k2)
            k4 = f(mu + h * k3)
            mu = mu + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(mu.copy())
    return np.array(out)


def fit_baseline(log: Log) -> list[tuple[float, float]]:
    """Per channel (a, b) of mu(k+1) = a mu(k) + b mu_ref(k), least squares."""
    out = []
    for c in range(log.mu.shape[1]):
        A = np.column_stack([log.mu[:-1, c], log.mu_ref[:-1, c]])
        (a, b), *_ = np.linalg.lstsq(A, log.mu[1:, c], rcond=None)
        out.append((float(a), float(b)))
    return out


def simulate_baseline(log: Log, baseline) -> np.ndarray:
    mu = np.zeros_like(log.mu)
    mu[0] = log.mu[0]
    for k in range(len(log.t) - 1):
        mu[k + 1] = [a * mu[k, c] + b * log.mu_ref[k, c] for c, (a, b) in enumerate(baseline)]
    return mu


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
    fig.savefig(path, dpi=100)
    plt.close(fig)
