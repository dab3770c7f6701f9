"""The measured signals between the samples, and the filters of eqs. 51-53 integrated exactly
over that reconstruction.

The commands are held over each period (zero-order hold), so mu is smooth within a period but
its derivative jumps at every sample: mu_dot = M(q)^-1 (mu_ref - C(q, mu) mu - g(q)) with the
new command. A spline through the samples (continuous derivatives) is wrong at those kinks, and
the straight line between samples misses the curvature within the period, an error of order T0^2
that the acceleration estimate multiplies by lambda: on noise-free logs it was the dominant
error of the identification (M to 3.5e-3 at T0 = 0.1 s, against 4e-5 with the exact
one-sided derivatives; measured, README). Here each period k gets its own cubic Hermite
interpolant of mu through mu(t_k) and mu(t_k+1) with the one-sided derivatives at both ends, the
*slopes* (:func:`model_slopes`: the model's mu_dot with the command acting in the period; the
secant, i.e. the straight line, before a model is known). A fractional input delay switches the
command within a period: mu then has a kink inside the period, which the cubic does not follow
(the derivatives at both ends are still the one-sided ones). q, whose derivative T(q) mu is
continuous and which enters the model only through slowly varying sines and cosines, is
reconstructed linearly (a cubic in q changed the error by less than 1 %, measured).

The filtered regressor of :meth:`amgen.identification.fit._Problem` needs ``Y(q, mu, 0)``,
``X = Y(q, 0, mu) - Y(q, 0, 0)`` and ``W`` (the derivative of X along q at mu held) along the
reconstruction; they are evaluated at NODES + 1 equispaced points of every period and filtered by
the cascade ``F^2``, ``F = lam / (s + lam)``, integrated exactly for the polynomial through those
points (:func:`filter_cascade`): over a period of length h the cascade's state moves as
``y1 -> e y1 + int lam e^{-lam (h - s)} x(s) ds`` and
``y2 -> e (y2 + lam h y1) + int lam^2 (h - s) e^{-lam (h - s)} x(s) ds``, ``e = exp(-lam h)``,
with the integrals of the Lagrange basis by Gauss-Legendre quadrature (exact to rounding for
these smooth integrands).
"""

from __future__ import annotations

import numpy as np

NODES = 3  # a cubic per period: NODES + 1 equispaced points, both samples included
QUADRATURE = 16  # Gauss-Legendre points of the weights: exact to rounding for lam h up to ~8
DIRECTIONAL_STEP = 1e-4  # fraction of a period for W's central difference along q (O(step^2))


def _lagrange(points: np.ndarray) -> np.ndarray:
    """The Lagrange basis of the NODES + 1 equispaced nodes on [0, 1] at ``points``."""
    nodes = np.linspace(0.0, 1.0, NODES + 1)
    basis = np.ones((NODES + 1, len(points)))
    for j in range(NODES + 1):
        for i in range(NODES + 1):
            if i != j:
                basis[j] *= (points - nodes[i]) / (nodes[j] - nodes[i])
    return basis


def cascade_weights(lam_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights (periods, NODES + 1) of the node values in the input terms of y1 and y2 over
    periods of lam h = ``lam_h``: the kernels lam e^{-lam (h - s)} and lam^2 (h - s)
    e^{-lam (h - s)} against the Lagrange basis, in the period's fraction sigma = s / h."""
    x, w = np.polynomial.legendre.leggauss(QUADRATURE)
    sigma, w = (x + 1) / 2, w / 2
    basis = _lagrange(sigma)
    lh = np.asarray(lam_h, float)[:, None]
    decay = np.exp(-lh * (1 - sigma[None, :]))
    first = lh * decay * w
    second = lh**2 * (1 - sigma[None, :]) * decay * w
    return first @ basis.T, second @ basis.T


def filter_cascade(t: np.ndarray, x: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """(F[x], F^2[x]) at the samples t, from rest at x(t_0), for x given on every period by its
    values at the NODES + 1 nodes (``x``: (periods, NODES + 1, ...)), exact for the polynomial
    through them (module docstring)."""
    h = np.diff(t)
    w1, w2 = cascade_weights(lam * h)
    decay = np.exp(-lam * h)
    inputs1 = np.einsum("kj,kj...->k...", w1, x)
    inputs2 = np.einsum("kj,kj...->k...", w2, x)
    y1 = np.empty((len(t),) + x.shape[2:])
    y2 = np.empty_like(y1)
    y1[0] = y2[0] = x[0, 0]
    for k in range(len(h)):
        y2[k + 1] = decay[k] * (y2[k] + lam * h[k] * y1[k]) + inputs2[k]
        y1[k + 1] = decay[k] * y1[k] + inputs1[k]
    return y1, y2


def hermite_nodes(t: np.ndarray, x: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Node values (periods, NODES + 1, columns) of the cubic Hermite interpolant of each period
    through x(t_k), x(t_k+1) with the derivatives ``start`` at t_k+ and ``end`` at t_k+1-
    (periods, columns). The secant as both derivatives gives the straight line."""
    s = np.linspace(0.0, 1.0, NODES + 1)[None, :, None]
    h = np.diff(t)[:, None, None]
    return (
        (2 * s**3 - 3 * s**2 + 1) * x[:-1, None]
        + (s**3 - 2 * s**2 + s) * h * start[:, None]
        + (3 * s**2 - 2 * s**3) * x[1:, None]
        + (s**3 - s**2) * h * end[:, None]
    )


def secant_slopes(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both ends' derivatives of the straight line between the samples."""
    secant = np.diff(x, axis=0) / np.diff(t)[:, None]
    return secant, secant


def model_slopes(module, pp, theta, t, q, mu, start_command, end_command):
    """One-sided mu_dot = M^-1 (mu_ref - C mu - g) of the model theta at the start of every period
    (q_k, mu_k, the command acting just after t_k) and at its end (q_k+1, mu_k+1, the command
    acting just before t_k+1), from the regressor (Y is affine in mu_dot). Where M is singular
    or the result not finite, the secant stays."""
    n = q.shape[1]
    zero = np.zeros((len(q), n))
    g = module.regressor(q, zero, zero, pp) @ theta
    M = np.stack(
        [module.regressor(q, zero, np.tile(e, (len(q), 1)), pp) @ theta - g for e in np.eye(n)],
        axis=2,
    )
    rest = module.regressor(q, mu, zero, pp) @ theta  # C mu + g
    slopes = []
    for at, command, secant in zip(
        (slice(None, -1), slice(1, None)), (start_command, end_command), secant_slopes(t, mu)
    ):
        with np.errstate(all="ignore"):
            solvable = np.abs(np.linalg.det(M[at])) > 0
            rate = secant.copy()
            rate[solvable] = np.linalg.solve(
                M[at][solvable], (command - rest[at])[solvable][..., None]
            )[..., 0]
        slopes.append(np.where(np.isfinite(rate), rate, secant))
    return slopes


def regressor_nodes(module, pp, rows, t, q, mu, start, end):
    """Y(q, mu, 0), X and W (module docstring) at the nodes of every period, each column of the
    regressor in its own row only (rows[j]: the model row of column j): (periods, NODES + 1, P)
    each."""
    n = q.shape[1]
    s = np.linspace(0.0, 1.0, NODES + 1)[None, :, None]
    dq = np.diff(q, axis=0)[:, None, :]
    qn = q[:-1, None, :] + s * dq
    mun = hermite_nodes(t, mu, start, end)
    shape = qn.shape[:2]
    flat = lambda x: x.reshape(-1, n)
    pick = (slice(None), np.asarray(rows), np.arange(len(rows)))
    zero = np.zeros((shape[0] * shape[1], n))

    def Y(qq, m, md):
        return module.regressor(flat(qq), flat(m), flat(md), pp)[pick].reshape(shape + (-1,))

    G = Y(qn, zero, zero)
    A = Y(qn, mun, zero)
    X = Y(qn, zero, mun) - G
    step = DIRECTIONAL_STEP * dq
    ahead = Y(qn + step, zero, mun) - Y(qn + step, zero, zero)
    behind = Y(qn - step, zero, mun) - Y(qn - step, zero, zero)
    W = (ahead - behind) / (2 * DIRECTIONAL_STEP * np.diff(t)[:, None, None])
    return A, X, W
