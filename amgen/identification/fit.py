"""Identification of the reference-velocity model from logs (eqs. 51-53), and validation.

Model: ``mu_ref = Y(q, mu, mu_dot) theta`` (the derived regressor; row i of theta divided by Gp_i).

Acceleration. The paper estimates mu_dot through the first-order filter F(s) = lambda / (s + lambda).
Filtering only the velocities would compare the lagged model output with the unlagged command and
bias the fit, so the *same* filter is applied to both sides: at slowly varying q the model is a
linear system in mu, which commutes with F, hence

    F[mu_ref] = Y(q, F[mu], d/dt F[mu]) theta.

The filter is applied twice, F^2 = (lambda / (s + lambda))^2, so that the acceleration estimate
d/dt F^2[mu] = lambda (F[mu] - F^2[mu]) is itself low-pass filtered: with a single F it would be
lambda (mu - F[mu]), carrying the raw measurement noise into the regressor and biasing the fit
(errors in variables). No numerical differentiation. The filter is integrated exactly between the
real time stamps (velocities linear between samples, commands held: the zero-order hold of the
logs), so irregular sampling is handled; the first
5 / lambda seconds (the filters' start-up) are left out of the fit. lambda defaults to
0.5 / median sampling period (5 rad/s at 0.1 s): fast enough to follow the vehicle, slow enough to
average the quantisation of the joint rates.

Robustness: isolated one-sample spikes (see :func:`reject_spikes`) are replaced by the mean of
their neighbours and counted; a channel that
was not recorded (constant) is reported; a row whose command and velocity were not excited is not
identified (its entries keep the description's values, flagged).

Methods: ``lsq``, linear least squares row by row (the rows have disjoint parameters) with column
scaling, condition numbers and standard errors; ``quasi-newton``, the paper's method: BFGS (scipy)
on the same cost ``sum ||F[mu_ref] - Y theta||^2`` over all rows at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear, minimize

from amgen import atomic
from amgen.errors import AmgenInputError
from amgen.identification.baseline import fit_baseline
from amgen.logs import MIN_SAMPLES, Log, check_informative, read_log
from amgen.model.description import RobotDescription
from amgen.runtime import loader


def reject_spikes(x: np.ndarray, threshold: float = 8.0) -> tuple[np.ndarray, int]:
    """Replace isolated one-sample spikes by the mean of their neighbours; return the count.

    A spike leaves both neighbours in the same direction by more than ``threshold`` robust
    deviations of the sample-to-sample change (at least 4 quantisation steps), while the neighbours
    agree with each other: a fast but real transition (a step response) is not one."""
    x = x.copy()
    steps = np.diff(x)
    values = np.unique(np.round(x, 12))
    quantum = float(np.min(np.diff(values))) if len(values) > 1 else 0.0
    scale = max(threshold * 1.4826 * float(np.median(np.abs(steps - np.median(steps)))), 4 * quantum, 1e-9)
    count = 0
    for k in range(1, len(x) - 1):
        up, down = x[k] - x[k - 1], x[k] - x[k + 1]
        if abs(up) > scale and abs(down) > scale and up * down > 0 and abs(x[k + 1] - x[k - 1]) < scale / 2:
            x[k] = 0.5 * (x[k - 1] + x[k + 1])
            count += 1
    return x, count


def first_order_filter(t: np.ndarray, x: np.ndarray, lam: float, held: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """F(s) = lam / (s + lam) along the columns of x, integrated exactly between the samples for x
    linear between them (a measured signal) or, with ``held``, constant from one sample to the next
    (a command under a zero-order hold); returns (F[x], d/dt F[x] = lam (x - F[x]))."""
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, len(t)):
        dt = t[k] - t[k - 1]
        a = math.exp(-lam * dt)
        if held:
            y[k] = x[k - 1] + (y[k - 1] - x[k - 1]) * a
        else:
            slope = (x[k] - x[k - 1]) / dt
            y[k] = x[k] - slope / lam + (y[k - 1] - x[k - 1] + slope / lam) * a
    return y, lam * (x - y)


@dataclass
class Identification:
    robot: str
    method: str
    lam: float
    names: list
    rows: list
    theta: np.ndarray
    std: np.ndarray
    identified: np.ndarray  # bool per theta
    condition: dict  # row -> condition number of the (column-scaled) regressor
    residual: dict  # row -> RMS of the fit residual
    column_rms: np.ndarray  # RMS of each regressor column: the effect of a unit of theta on mu_ref
    samples: int
    seconds: float
    notes: list


class _Problem:
    """Filtered data and the regressor at every sample, built once."""

    def __init__(self, desc: RobotDescription, log: Log, lam: float | None):
        self.desc = desc
        self.model = loader.python_module(desc)
        self.pp = self.model.prepare()
        n = desc.n
        self.notes = list(log.notes)
        mu = log.mu.copy()
        for c in range(n):
            mu[:, c], spikes = reject_spikes(mu[:, c])
            if spikes:
                self.notes.append(f"mu{c}: {spikes} spike(s) replaced by the mean of their neighbours")
        self.lam = lam if lam else 0.5 / float(np.median(np.diff(log.t)))
        mu_1, _ = first_order_filter(log.t, mu, self.lam)
        mu_f, mu_dot_f = first_order_filter(log.t, mu_1, self.lam)  # d/dt F^2[mu] = lam (F[mu] - F^2[mu])
        ref_1, _ = first_order_filter(log.t, log.mu_ref, self.lam, held=True)
        ref_f, _ = first_order_filter(log.t, ref_1, self.lam)
        keep = log.t >= log.t[0] + 5.0 / self.lam
        self.samples = int(keep.sum())
        if self.samples < MIN_SAMPLES:
            raise AmgenInputError(f"{log.path}: {self.samples} samples after the filter start-up; too few")
        self.b = ref_f[keep]
        self.Y = np.array([self.model.regressor(q, m, md, self.pp) for q, m, md in
                           zip(log.q[keep], mu_f[keep], mu_dot_f[keep])])
        self.rows = [self.model.THETA_ROWS[j] for j in range(len(self.model.THETA_NAMES))]
        self.names = list(self.model.THETA_NAMES)
        self.theta0 = np.asarray(self.model.base_parameters(self.pp), float)
        self.excited = [bool(np.ptp(log.mu_ref[:, i]) > 0 or np.ptp(log.mu[:, i]) > 0) for i in range(n)]
        for i, ok in enumerate(self.excited):
            if not ok:
                self.notes.append(f"row {i} ({desc.velocities[i]}): neither commanded nor moving; not identified")

    def columns(self, i):
        return [j for j, r in enumerate(self.rows) if r == i]


def _lsq(problem: _Problem, log_path: str):
    theta, std = problem.theta0.copy(), np.zeros_like(problem.theta0)
    identified = np.zeros(len(theta), bool)
    condition, residual = {}, {}
    for i in range(problem.desc.n):
        cols = problem.columns(i)
        if not problem.excited[i]:
            continue
        A, b = problem.Y[:, i, cols], problem.b[:, i]
        scale = np.linalg.norm(A, axis=0)
        if np.any(scale == 0) or np.linalg.matrix_rank(A / np.where(scale > 0, scale, 1)) < len(cols):
            dead = [problem.names[c] for c, s in zip(cols, scale) if s == 0] or [problem.names[c] for c in cols]
            raise AmgenInputError(f"{log_path}: rank-deficient excitation in row {i} ({problem.desc.velocities[i]}): "
                                  f"the log does not excite {', '.join(dead[:6])}; excite more channels or longer")
        x, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
        theta[cols] = x / scale
        r = b - A @ theta[cols]
        dof = max(len(b) - len(cols), 1)
        cov = (r @ r / dof) * np.linalg.inv((A / scale).T @ (A / scale))
        std[cols] = np.sqrt(np.diag(cov)) / scale
        identified[cols] = True
        condition[i] = float(np.linalg.cond(A / scale))
        residual[i] = float(np.sqrt(np.mean(r ** 2)))
    return theta, std, identified, condition, residual


def _quasi_newton(problem: _Problem, start: np.ndarray):
    """BFGS on sum_i ||A_i theta_i - b_i||^2 over all excited rows at once (column-scaled)."""
    active = [j for j, r in enumerate(problem.rows) if problem.excited[r]]
    scale = np.array([np.linalg.norm(problem.Y[:, problem.rows[j], j]) or 1.0 for j in active])
    blocks = [(i, [active.index(j) for j in problem.columns(i)], problem.columns(i))
              for i in range(problem.desc.n) if problem.excited[i]]

    def cost(x):
        value, grad = 0.0, np.zeros_like(x)
        for i, local, cols in blocks:
            A = problem.Y[:, i, cols] / scale[local]
            r = A @ x[local] - problem.b[:, i]
            value += r @ r
            grad[local] += 2 * A.T @ r
        return value, grad

    result = minimize(cost, start[active] * scale, jac=True, method="BFGS", options={"gtol": 1e-10, "maxiter": 20000})
    theta = problem.theta0.copy()
    theta[active] = result.x / scale
    return theta, result


def identify(desc: RobotDescription, log: Log, method: str = "lsq", lam: float | None = None,
             start: np.ndarray | None = None) -> Identification:
    clock = time.perf_counter()
    problem = _Problem(desc, log, lam)
    theta, std, identified, condition, residual = _lsq(problem, log.path)
    notes = problem.notes
    if method == "quasi-newton":
        theta_qn, result = _quasi_newton(problem, problem.theta0 if start is None else start)
        notes = notes + [f"BFGS: {result.nit} iterations, {result.message}"]
        theta = theta_qn
        for i in condition:
            cols = problem.columns(i)
            residual[i] = float(np.sqrt(np.mean((problem.b[:, i] - problem.Y[:, i, cols] @ theta[cols]) ** 2)))
    elif method != "lsq":
        raise AmgenInputError(f"--method: {method!r} is not lsq or quasi-newton")
    column_rms = np.array([np.sqrt(np.mean(problem.Y[:, r, j] ** 2)) for j, r in enumerate(problem.rows)])
    return Identification(desc.name, method, problem.lam, problem.names, problem.rows, theta, std, identified,
                          condition, residual, column_rms, problem.samples, time.perf_counter() - clock, notes)


def model_from_theta(module, pp, q, mu, theta):
    """(M, C mu, g) of the identified model, straight from theta: Y is linear in mu_dot."""
    n = len(q)
    zero = np.zeros(n)
    g = module.regressor(q, zero, zero, pp) @ theta
    C_mu = module.regressor(q, mu, zero, pp) @ theta - g
    M = np.column_stack([module.regressor(q, zero, np.eye(n)[j], pp) @ theta - g for j in range(n)])
    return M, C_mu, g


# --------------------------------------------------------------------------------------------
# From theta to physical parameters


def physical_parameters(desc: RobotDescription, result: Identification) -> tuple[dict, float]:
    """Masses, inertias, Gb, Gd that reproduce theta best, with the lengths, gravity and Gp (the scale
    that theta = c(p) / Gp cannot see) fixed at the description's values. theta is linear in these
    unknowns. Each theta is weighted by its effect on mu_ref (its regressor column's RMS), masses are
    kept > 0 and inertias and gains >= 0 (bounded least squares), and directions theta does not
    determine stay at the defaults (a small Tikhonov term in relative units). Returns (values, the
    RMS mismatch in mu_ref units, m/s or rad/s, of the model with these values against theta)."""
    model = loader.python_module(desc)
    base = desc.defaults()
    masses = {desc.base_mass} | {j.mass for j in desc.joints}
    inertias = {desc.base_yaw_inertia} | {j.inertia for j in desc.joints}
    unknowns = [(p.name, None) for p in desc.parameters if p.name in masses | inertias]
    unknowns += [(g, i) for g in ("Gb", "Gd") for i in range(desc.n)]

    def with_steps(steps, units):
        values = {k: (list(v) if isinstance(v, list) else v) for k, v in base.items()}
        for (name, i), step, unit in zip(unknowns, steps, units):
            if i is None:
                values[name] += step * unit
            else:
                values[name][i] += step * unit
        return values

    def theta_of(values):
        return np.asarray(model.base_parameters(model.prepare(values)), float)

    reference = np.array([base[name] if i is None else base[name][i] for name, i in unknowns])
    units = np.where(reference != 0, np.abs(reference), 1.0)
    theta0 = theta_of(base)
    A = np.column_stack([theta_of(with_steps(np.eye(len(unknowns))[k], units)) - theta0 for k in range(len(unknowns))])
    w = np.where(result.identified, result.column_rms, 0.0)
    floor = np.array([1e-6 if name in masses else 0.0 for name, _ in unknowns])
    lower = (floor - reference) / units
    ridge = 1e-6 * max(float(np.max(np.abs(A * w[:, None]))), 1e-300)
    system = np.vstack([A * w[:, None], ridge * np.eye(len(unknowns))])
    target = np.concatenate([(result.theta - theta0) * w, np.zeros(len(unknowns))])
    steps = lsq_linear(system, target, bounds=(lower, np.inf)).x
    values = with_steps(steps, units)
    mismatch = (theta_of(values) - result.theta) * w
    return values, float(np.sqrt(np.mean(mismatch[result.identified] ** 2)))


def write_parameters(path: Path, desc: RobotDescription, result: Identification, log_path: str,
                     values: dict, mismatch: float, baseline) -> None:
    """PARAMS.toml: [identification], [theta], [theta_std], [parameters]; and PARAMS.h, a C
    initializer of the generated parameter struct."""
    def number(v):
        if not math.isfinite(float(v)):
            raise AmgenInputError(f"{path}: refusing to write a non-finite value ({v}): the log "
                                  "does not determine the parameters; nothing written")
        return repr(float(v))

    lines = [f"# Identified by `amgen identify` from {log_path}; robot {desc.name}.",
             "# [parameters] is what `amgen simulate --params`, `amgen eval --params` and the generated C",
             "# (PARAMS.h beside this file) take; [theta] are the base parameters themselves.",
             "", "[identification]", f'robot = "{desc.name}"', f'method = "{result.method}"',
             f"lambda = {number(result.lam)}", f"samples = {result.samples}", f"seconds = {number(result.seconds)}",
             f"theta_mismatch_of_parameters = {number(mismatch)}",
             "notes = [" + ", ".join(f'"{n}"' for n in result.notes) + "]",
             "condition = { " + ", ".join(f"row{i} = {number(c)}" for i, c in result.condition.items()) + " }",
             "", "[theta]"]
    lines += [f"{name} = {number(v)}" + ("" if ok else "  # not identified: description value")
              for name, v, ok in zip(result.names, result.theta, result.identified)]
    lines += ["", "[theta_std]"] + [f"{name} = {number(s)}" for name, s in zip(result.names, result.std)]
    lines += ["", "# first-order baseline per channel, mu(k+1) = a mu(k) + b mu_ref(k), for validation", "[baseline]",
              "a = [" + ", ".join(number(a) for a, _ in baseline) + "]",
              "b = [" + ", ".join(number(b) for _, b in baseline) + "]"]
    lines += ["", "# masses, inertias, Gb, Gd fitted to theta; lengths, g0 and Gp as in the description",
              "[parameters]"]
    for p in desc.parameters:
        v = values[p.name]
        lines.append(f"{p.name} = " + ("[" + ", ".join(number(x) for x in v) + "]" if p.is_vector else number(v)))
    initializer = ", ".join("{ " + ", ".join(f"AM_REAL({number(x)})" for x in values[p.name]) + " }" if p.is_vector
                            else f"AM_REAL({number(values[p.name])})" for p in desc.parameters)
    header = (
        f"/* Identified parameters of robot {desc.name} (amgen identify, {result.method}), see {path.name}. */\n"
        f"#define AM_{desc.name.upper()}_IDENTIFIED_PARAMS {{ {initializer} }}\n")
    atomic.write_text(path, "\n".join(lines) + "\n")
    atomic.write_text(path.with_suffix(".h"), header)


def identify_file(desc: RobotDescription, log_path: str | Path, method: str = "lsq",
                  lam: float | None = None, fraction: float = 1.0) -> tuple[Identification, Log]:
    """:func:`identify` on the first ``fraction`` of a log file."""
    log = read_log(log_path, desc.n)
    if not 0 < fraction <= 1:
        raise AmgenInputError("--fraction must be in (0, 1]")
    log = log.slice(0, round(fraction * len(log.t)))
    check_informative(log)  # nothing excited: an error, not 0 parameters and NaN in the file
    if lam is not None and not lam > 0:
        raise AmgenInputError("--lambda must be > 0")
    return identify(desc, log, method, lam), log


def write_identification(out: Path, desc: RobotDescription, result: Identification,
                         log: Log) -> float:
    """PARAMS.toml and PARAMS.h with the physical parameters and the baseline; returns the RMS
    mismatch of the physical parameters against theta."""
    values, mismatch = physical_parameters(desc, result)
    write_parameters(out, desc, result, log.path, values, mismatch, fit_baseline(log))
    return mismatch


def summary_lines(desc: RobotDescription, result: Identification, mismatch: float,
                  out: Path) -> list[str]:
    lines = [f"{desc.name}: {len(result.theta)} base parameters ({int(result.identified.sum())} "
             f"identified) from {result.samples} samples, {result.method}, lambda "
             f"{result.lam:.3g} rad/s, {result.seconds:.3f} s"]
    lines += [f"  note: {note}" for note in result.notes]
    lines.append("  condition numbers (column-scaled): " + ", ".join(
        f"{desc.velocities[i]} {c:.3g}" for i, c in result.condition.items()))
    lines.append(f"  physical parameters reproduce theta to {mismatch:.2e} (mu_ref units) -> "
                 f"{out}, {out.with_suffix('.h')}")
    return lines
