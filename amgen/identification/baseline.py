"""The first-order baseline a model must beat: per channel ``mu(k+1) = a mu(k) + b mu_ref(k)``,
fitted by least squares on the identification log and simulated on a validation log."""

from __future__ import annotations

import numpy as np

from amgen.logs import Log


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
