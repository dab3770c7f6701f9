"""Excitation logs from the plant simulator (``amgen excite``) (Figs. 8-9).

Excitation references, seeded, within the velocity limits: on every channel a sum of four
sinusoids (random frequencies and phases) plus, or instead, steps of random amplitude held for
random times. ``kind``: ``ident`` (both, for identification), ``smooth`` (sinusoids only) and
``steps`` (steps only), the two validation signals of the paper's Figs. 8 and 9. The plant is the
generated C plant (eq. 49, RK4); the log has the simulator's format (t, q, mu, mu_ref), optionally
with sensor noise and the joint-rate quantisation seen on real servos.

"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amgen.errors import AmgenInputError
from amgen.logs import Log, write_log
from amgen.model.description import RobotDescription
from amgen.model.hardware import JOINT_RATE_QUANTUM, default_limits, sensor_noise
from amgen.model.parameters import resolve_parameters
from amgen.runtime import loader
from amgen.runtime.delay import DelayLine

AMPLITUDES = (1.0, 1.0, 0.5, 0.5)  # v_f, v_l [m/s], v_e [m/s], omega [rad/s]; joints: 1.2 rad/s
JOINT_AMPLITUDE = 1.2
KINDS = ("ident", "smooth", "steps")


def excitation(
    n: int, duration: float, T0: float, kind: str = "ident", seed: int = 0
) -> np.ndarray:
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
                u[k : k + hold, c] += level
                k += hold
    lower, upper = default_limits(n)
    return t, np.clip(u * amplitude, lower, upper)


def record(
    desc: RobotDescription,
    t: np.ndarray,
    mu_ref: np.ndarray,
    values: dict,
    substeps: int = 10,
    noise: bool = False,
    seed: int = 0,
    delay=None,
) -> Log:
    """The plant's response to mu_ref (held over each period, delayed by ``delay`` per channel,
    :mod:`amgen.runtime.delay`), from rest at the origin; with ``noise``, the sensor noise of
    :func:`amgen.model.hardware.sensor_noise` and the servos' rate quantisation."""
    T0 = float(t[1] - t[0])
    plant = loader.CPlant(desc, values, T0, substeps)
    line = DelayLine(delay if delay is not None else [0.0] * desc.n, T0, substeps)
    q, mu = np.zeros(desc.n), np.zeros(desc.n)
    qs, mus = [], []
    for k in range(len(t)):
        qs.append(q.copy())
        mus.append(mu.copy())
        if k + 1 < len(t):
            for duration, steps, command in line.pieces(mu_ref[k]):
                q, mu = plant.control.plant_step(
                    plant.pp, np.array(command), np.zeros(desc.n), duration, steps, q, mu
                )
    qs, mus = np.array(qs), np.array(mus)
    if noise:
        noise_q, noise_mu = sensor_noise(desc.n)
        rng = np.random.default_rng(seed + 1)
        qs = qs + rng.standard_normal(qs.shape) * np.array(noise_q)
        mus = mus + rng.standard_normal(mus.shape) * np.array(noise_mu)
        mus[:, 4:] = np.round(mus[:, 4:] / JOINT_RATE_QUANTUM) * JOINT_RATE_QUANTUM
    return Log("simulated", t, qs, mus, mu_ref)


def excite(
    desc: RobotDescription,
    out: Path,
    kind: str = "ident",
    duration: float = 120.0,
    dt: float = 0.1,
    seed: int = 0,
    noise: bool = False,
    values: dict | None = None,
    delay=None,
) -> Log:
    """``amgen excite``: record the plant's response to an excitation into ``out``."""
    if not duration > 0 or not dt > 0:
        raise AmgenInputError("--duration and --dt must be > 0")
    t, mu_ref = excitation(desc.n, duration, dt, kind, seed)
    log = record(
        desc, t, mu_ref, resolve_parameters(desc, values), noise=noise, seed=seed, delay=delay
    )
    write_log(log, out)
    return log
