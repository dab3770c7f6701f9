"""Open-loop simulation of the identified model along a log, fast enough to be optimized.

Validation (and the output-error fit) drives ``mu_hat_dot = M(q)^-1 (mu_ref(t - d) - C(q, mu_hat)
mu_hat - g(q))`` with the logged commands along the logged arm configuration, q held at q(t_k) over
each period, by classical RK4 with ``SUBSTEPS`` substeps per period. The regressor is affine in
mu_dot and quadratic in mu (C(q, mu) mu is quadratic, Gb mu linear), so at each sample

    Y(q_k, mu, mu_dot) = G_k + sum_i mu_i L_ki + sum_{i<=j} mu_i mu_j Q_kij + sum_j mu_dot_j B_kj

exactly; the tensors are built once per log from 1 + n + 2n + n(n-1)/2 batched regressor evaluations
over the samples (polarization) and contracted with theta per simulation, which is then a handful of
small array operations per RK4 stage. Many theta (the columns of a finite-difference Jacobian) are
simulated at once along a batch axis. Each column of Y belongs to one row of the model (row j of
theta), so the tensors are stored per column: G (N, P), B (N, n, P), L (N, n, P), Q (N, pairs + n,
P) (the products mu_i mu_j, i < j, then the squares).
"""

from __future__ import annotations

import numpy as np

from amgen.identification.structure import delayed_command

SUBSTEPS = 10
DIVERGED = 1e6  # |mu_hat| beyond this (m/s, rad/s): the candidate model is unstable


class Tensors:
    def __init__(self, module, pp, q: np.ndarray):
        n = q.shape[1]
        self.n = n
        rows = np.asarray(module.THETA_ROWS)
        self.rows = rows
        P = len(rows)
        self.pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        self.I = np.array([i for i, _ in self.pairs] + list(range(n)), int)
        self.J = np.array([j for _, j in self.pairs] + list(range(n)), int)
        N = len(q)
        self.G = np.empty((N, P))
        self.B = np.empty((N, n, P))
        self.L = np.empty((N, n, P))
        self.Q = np.empty((N, len(self.I), P))  # off-diagonal pairs, then the squares
        zero, eye, cols = np.zeros(n), np.eye(n), np.arange(P)

        def y(m, md):  # the regressor at every sample, each column in its own row
            return module.regressor(q, np.tile(m, (N, 1)), np.tile(md, (N, 1)), pp)[:, rows, cols]

        g = y(zero, zero)
        self.G[:] = g
        plus = [y(eye[i], zero) - g for i in range(n)]
        minus = [y(-eye[i], zero) - g for i in range(n)]
        for i in range(n):
            self.B[:, i] = y(zero, eye[i]) - g
            self.L[:, i] = 0.5 * (plus[i] - minus[i])
            self.Q[:, len(self.pairs) + i] = 0.5 * (plus[i] + minus[i])
        for p, (i, j) in enumerate(self.pairs):
            self.Q[:, p] = y(eye[i] + eye[j], zero) - g - plus[i] - plus[j]

    def contract(self, thetas: np.ndarray):
        """For a batch of theta (B, P): g (B, N, n), M^-1 (B, N, n, n), L (B, N, n, n) with
        L[..., r, i] the coefficient of mu_i in row r, Q (B, N, n, pairs + n) the coefficients of
        the products mu_I mu_J (``self.I``, ``self.J``: the pairs i < j, then the squares); and a
        flag per theta, False where M is singular or not finite."""
        Bn, P = thetas.shape
        R = np.zeros((Bn, P, self.n))
        R[:, np.arange(P), self.rows] = thetas
        g = np.einsum("kp,bpr->bkr", self.G, R, optimize=True)
        M = np.einsum("kjp,bpr->bkrj", self.B, R, optimize=True)
        L = np.einsum("kip,bpr->bkri", self.L, R, optimize=True)
        Q = np.einsum("kap,bpr->bkra", self.Q, R, optimize=True)
        ok = np.all(np.isfinite(M), axis=(1, 2, 3))
        det = np.linalg.det(np.where(np.isfinite(M), M, 0.0))
        ok &= np.all(np.abs(det) > 1e-300, axis=1)
        Minv = np.empty_like(M)
        Minv[ok] = np.linalg.inv(M[ok])
        Minv[~ok] = 0.0
        return g, Minv, L, Q, ok


def substep_commands(t: np.ndarray, mu_ref: np.ndarray, delays) -> np.ndarray:
    """U[k, s] = the command acting on substep s of period k: mu_ref_c(t_k + s h_k - d_c)."""
    h = np.diff(t) / SUBSTEPS
    times = t[:-1, None] + h[:, None] * np.arange(SUBSTEPS)[None, :]
    U = np.empty(times.shape + (mu_ref.shape[1],))
    for c, d in enumerate(delays):
        s, values = delayed_command(t, mu_ref[:, c : c + 1], float(d))
        index = np.clip(np.searchsorted(s, times + 1e-9 * h[:, None], "right") - 1, 0, len(s) - 1)
        U[..., c] = values[index, 0]
    return U


def simulate(
    tensors: Tensors, thetas: np.ndarray, t: np.ndarray, U: np.ndarray, mu0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """mu_hat (B, N, n) for a batch of theta (B, P) from mu_hat(t_0) = mu0, and a flag per theta
    (False: singular M or a diverging simulation; its mu_hat is then not meaningful). ``U``: the
    substep commands (N - 1, SUBSTEPS, n), or one set per theta (B, N - 1, SUBSTEPS, n)."""
    thetas = np.atleast_2d(thetas)
    g, Minv, L, Q, ok = tensors.contract(thetas)
    Bn, N, n = g.shape
    # mu_dot = V - A z with z = [mu, mu_I mu_J], A = M^-1 [L | Q], V = M^-1 (u - g)
    A = np.matmul(Minv, np.concatenate([L, Q], axis=3))  # (B, N, n, n + pairs + n)
    Ub = np.broadcast_to(U, (Bn,) + U.shape) if U.ndim == 3 else U
    # V: (B, N - 1, S, n)
    V = np.matmul(Minv[:, :-1, None], (Ub - g[:, :-1, None, :])[..., None])[..., 0]
    mu = np.broadcast_to(mu0, (Bn, n)).astype(float).copy()
    out = np.empty((Bn, N, n))
    left, right = tensors.I, tensors.J  # z = [mu, mu_left mu_right]
    out[:, 0] = mu

    for k in range(N - 1):
        h = (t[k + 1] - t[k]) / SUBSTEPS
        Ak, Vk = A[:, k], V[:, k]

        def f(m, v, Ak=Ak):
            z = np.concatenate([m, m[:, left] * m[:, right]], axis=1)
            return v - np.matmul(Ak, z[..., None])[..., 0]

        for s in range(SUBSTEPS):
            v = Vk[:, s]
            k1 = f(mu, v)
            k2 = f(mu + h / 2 * k1, v)
            k3 = f(mu + h / 2 * k2, v)
            k4 = f(mu + h * k3, v)
            mu = mu + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        bad = ~np.all(np.abs(mu) < DIVERGED, axis=1)
        if np.any(bad):
            ok &= ~bad
            mu[bad] = 0.0
        out[:, k + 1] = mu
    out[~ok] = 0.0
    return out, ok
