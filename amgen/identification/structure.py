"""Model structure that real logs need, each part optional and reported in the notes:

* the placeholder first sample (a row of zeros that some loggers write before the first real
  reading): detected and dropped (:func:`drop_placeholder`);
* a per-channel input delay (dead time) d_i: channel i responds to ``mu_ref_i(t - d_i)``. The logs
  hold the commands under a zero-order hold, so the delayed command is again piecewise constant,
  with its switching instants moved by d_i; :func:`delayed_held_filter` integrates the filter over
  those pieces exactly. Delays are multiples of ``T0 / DELAY_STEPS`` (fractional delays allowed;
  with the default 10 RK4 substeps per period the switching instants then fall on substep
  boundaries, so the validation's simulation integrates each piece exactly);
* a robust loss (Huber) against outliers on every channel, in addition to the replacement of
  isolated one-sample spikes (:func:`amgen.identification.fit.reject_spikes`).
"""

from __future__ import annotations

import math

import numpy as np

from amgen.logs import Log

DELAY_STEPS = 10  # delay resolution: T0 / DELAY_STEPS
HUBER_K = 1.345  # Huber threshold in robust standard deviations (95 % efficiency, Gaussian noise)


def drop_placeholder(log: Log) -> Log:
    """Without its first sample if that sample is a placeholder: q and mu exactly zero while the
    second sample's coordinates are further from zero than the measured velocities can carry them
    in one period (a real start from rest at the origin, as in simulated logs, is kept)."""
    if len(log.t) < 3 or np.any(log.q[0] != 0) or np.any(log.mu[0] != 0):
        return log
    dt = log.t[1] - log.t[0]
    reach = 2.0 * dt * (np.max(np.abs(log.mu[1:]), axis=0) + 1e-9) + 1e-6
    jumped = np.abs(log.q[1]) > reach
    if not np.any(jumped):
        return log
    out = log.slice(1, len(log.t))
    names = ", ".join(f"q{c}" for c in np.flatnonzero(jumped)[:3])
    out.notes.append(
        f"first sample dropped: a placeholder of zeros ({names} jump from 0 by more "
        f"than the velocities allow in one period)"
    )
    return out


def delay_grid(T0: float, max_delay: float) -> np.ndarray:
    """Candidate delays: 0, T0 / DELAY_STEPS, ... up to max_delay."""
    step = T0 / DELAY_STEPS
    return np.arange(int(math.floor(max_delay / step + 1e-9)) + 1) * step


def delayed_command(t: np.ndarray, u: np.ndarray, delay: float) -> tuple[np.ndarray, np.ndarray]:
    """The held command u delayed by ``delay`` as (switching instants, values): value[j] holds on
    [s_j, s_j+1). Before the log's first command the first command is assumed (the log has no
    earlier one)."""
    s = np.union1d(t, t + delay)
    s = s[s <= t[-1]]
    index = np.clip(
        np.searchsorted(t, s - delay + 1e-12 * max(1.0, abs(t[-1])), "right") - 1, 0, len(t) - 1
    )
    return s, u[index]


def held_commands_at_period_ends(
    t: np.ndarray, u: np.ndarray, delays
) -> tuple[np.ndarray, np.ndarray]:
    """The delayed held command u_c(. - d_c) acting just after t_k and just before t_k+1, for
    every period k: (periods, channels) each. Without a delay both are u(t_k); a fractional delay
    switches the command within the period (between the two)."""
    h = np.diff(t)
    start, end = np.empty((len(h), u.shape[1])), np.empty((len(h), u.shape[1]))
    for c, d in enumerate(delays):
        for out, times in ((start, t[:-1] - d + 1e-9 * h), (end, t[1:] - d - 1e-9 * h)):
            out[:, c] = u[np.clip(np.searchsorted(t, times, "right") - 1, 0, len(t) - 1), c]
    return start, end


def delayed_held_filter(t: np.ndarray, u: np.ndarray, lam: float, delay: float) -> np.ndarray:
    """F^2[u(. - delay)] at the samples t for a held command u (columns), F = lam / (s + lam),
    integrated exactly over the pieces of the delayed command (from rest at u(t0)): over a piece
    of length h with the value v, y1 -> v + (y1 - v) e, y2 -> v + (y2 - v + lam h (y1 - v)) e,
    e = exp(-lam h) (the cascade's exact solution)."""
    s, values = delayed_command(t, u, delay)
    y1 = np.empty((len(s),) + u.shape[1:])
    y2 = np.empty_like(y1)
    y1[0] = y2[0] = values[0]
    h = np.diff(s)
    decay = np.exp(-lam * h)
    for j in range(1, len(s)):
        v, e = values[j - 1], decay[j - 1]
        d1 = y1[j - 1] - v
        y1[j] = v + d1 * e
        y2[j] = v + (y2[j - 1] - v + lam * h[j - 1] * d1) * e
    return y2[np.searchsorted(s, t)]


def robust_scale(r: np.ndarray) -> float:
    """1.4826 MAD of the residuals r: their standard deviation if Gaussian, blind to outliers."""
    return 1.4826 * float(np.median(np.abs(r - np.median(r))))


def huber_weights(r: np.ndarray, scale: float, k: float = HUBER_K) -> np.ndarray:
    """IRLS weights of the Huber loss for residuals r at the robust scale ``scale``: 1 where
    |r| <= k scale, k scale / |r| beyond (all 1 when the scale is 0)."""
    if not scale > 0:
        return np.ones(len(r))
    return np.minimum(1.0, k * scale / np.maximum(np.abs(r), 1e-300))
