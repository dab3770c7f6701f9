"""Side-by-side comparison of the two identification methods of ``amgen.identification.fit``:
``lsq``
(linear least squares, row by row) and ``quasi-newton`` (BFGS on the same cost, all rows at once).

Run from the project root::

    python benchmarks/identification.py

Logs (the same ones for both methods):

- simulated with ``amgen.identification.excitation`` for the bundled robot ``paper`` (its default
parameters are
  the true model): T0 = 0.1 s (120 s) and T0 = 0.01 s (60 s), each noise-free and with the
  simulator's sensor noise and joint-rate quantisation;
- the real flight log ``../shared/data/flight_ident_1.csv`` (robot ``hexacopter-flight``, first
  70 % of the samples); skipped with a message when the file is absent.

Printed per log and method, as one Markdown table:

- wall time of ``identify`` (filtering, regressor and fit), best of 3 runs, ``time.perf_counter``;
- simulated logs only: relative error of the identified M, C mu and g against the true model at
  200 random states within the range the log covers, ``max over states of max|A_hat - A| / max|A|``;
- RMS residual of the fit (mean over the rows of ``Identification.residual``);
- quasi-newton only: the largest difference of its theta from the lsq theta, weighted by effect,
  ``max_j |theta_qn_j - theta_lsq_j| * column_rms_j / RMS(mu_ref)``, and a second run started from
  the perturbed lsq theta ``theta_lsq * (1 + 0.3 N(0, 1))`` (seeded): the relative difference of
  its cost ``sum ||F[mu_ref] - Y theta||^2`` from that of the default start, and whether they agree
  to 1e-6 (the same optimum).

Timings are informative only; nothing is asserted.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from amgen.identification.excitation import excitation, record
from amgen.identification.fit import Options, identify, model_from_theta
from amgen.logs import read_log
from amgen.model.description import load_description
from amgen.runtime import loader

ROOT = Path(__file__).resolve().parent.parent
FLIGHT_LOG = ROOT.parent / "shared" / "data" / "flight_ident_1.csv"
SIMULATED = [
    (0.1, 120.0, False),
    (0.1, 120.0, True),
    (0.01, 60.0, False),
    (0.01, 60.0, True),
]  # T0, duration, noise
REPEATS, STATES, SAME_COST = 3, 200, 1e-6
PAPER = Options(delay="none", loss="linear")  # the paper's structure: no delay, plain squares


def best_of(fn, repeats=REPEATS):
    """(best wall time, result of the last call)."""
    best = float("inf")
    for _ in range(repeats):
        clock = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - clock)
    return best, result


def simulated_log(desc, T0, duration, noise, seed=1):
    t, mu_ref = excitation(desc.n, duration, T0, "ident", seed)
    return record(desc, t, mu_ref, desc.defaults(), noise=noise, seed=seed + 1)


def cost(result):
    """sum over rows and samples of the squared residual (residual[i] is the RMS of row i)."""
    return result.samples * sum(r**2 for r in result.residual.values())


def model_errors(desc, log, theta, seed=0):
    """(err M, err C mu, err g): max over random states of max|A_hat - A| / max|A|."""
    module = loader.python_module(desc)
    pp = module.prepare(desc.defaults())
    rng = np.random.default_rng(seed)
    q_lo, q_hi = log.q.min(axis=0), log.q.max(axis=0)
    mu_max = np.abs(log.mu).max(axis=0)
    errors = np.zeros(3)
    for _ in range(STATES):
        q, mu = rng.uniform(q_lo, q_hi), rng.uniform(-mu_max, mu_max)
        true = module.mass_matrix(q, pp), module.coriolis_mu(q, mu, pp), module.gravity(q, pp)
        fitted = model_from_theta(module, pp, q, mu, theta)
        rel = [np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)) for a, b in zip(fitted, true)]
        errors = np.maximum(errors, rel)
    return errors


def compare(desc, log, label, truth=True):
    """Table rows (lists of cells) of both methods on one log."""
    wall_lsq, lsq = best_of(lambda: identify(desc, log, "lsq", options=PAPER))
    wall_qn, qn = best_of(lambda: identify(desc, log, "quasi-newton", options=PAPER))
    rng = np.random.default_rng(7)
    start = lsq.theta * (1 + 0.3 * rng.standard_normal(len(lsq.theta)))
    perturbed = identify(desc, log, "quasi-newton", start=start, options=PAPER)
    mu_ref_rms = float(np.sqrt(np.mean(log.mu_ref**2)))
    dtheta = np.max(np.abs(qn.theta - lsq.theta) * qn.column_rms) / mu_ref_rms
    dcost = abs(cost(perturbed) - cost(qn)) / cost(qn)
    rows = []
    for method, wall, result in (("lsq", wall_lsq, lsq), ("quasi-newton", wall_qn, qn)):
        errors = [f"{e:.1e}" for e in model_errors(desc, log, result.theta)] if truth else ["-"] * 3
        extra = (
            ["-", "-"]
            if method == "lsq"
            else [f"{dtheta:.1e}", f"{dcost:.1e} ({'yes' if dcost <= SAME_COST else 'no'})"]
        )
        residual = np.mean(list(result.residual.values()))
        rows.append(
            [label, str(result.samples), method, f"{wall:.3f}", *errors, f"{residual:.3e}", *extra]
        )
    return rows


def print_table(rows):
    header = [
        "log",
        "samples",
        "method",
        "wall [s]",
        "err M",
        "err C mu",
        "err g",
        "RMS residual",
        "dtheta vs lsq",
        "perturbed start: dcost (same?)",
    ]
    widths = [max(len(r[c]) for r in rows + [header]) for c in range(len(header))]
    line = lambda cells: "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"
    print(line(header))
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print(line(row))


def main():
    clock = time.perf_counter()
    rows = []
    paper = load_description("paper")
    for T0, duration, noise in SIMULATED:
        label = f"paper T0={T0:g} s {duration:g} s {'noisy' if noise else 'noise-free'}"
        rows += compare(paper, simulated_log(paper, T0, duration, noise), label)
    if FLIGHT_LOG.is_file():
        flight = load_description("hexacopter-flight")
        log = read_log(FLIGHT_LOG, flight.n)
        rows += compare(
            flight, log.slice(0, int(0.7 * len(log.t))), "flight_ident_1 (first 70 %)", truth=False
        )
    else:
        print(f"{FLIGHT_LOG}: not found; the real flight log is skipped")
    print_table(rows)
    print(f"\ntotal {time.perf_counter() - clock:.1f} s")


if __name__ == "__main__":
    main()
