"""Cross-checks of a robot's generated model: ``amgen verify`` and the test suite run these.

Every check returns a :class:`CheckResult` (a measured value against a limit). Tolerances:

* backends in double vs the SymPy expressions: 1e-12 relative. Each generated function is a few
  hundred flops on O(1) values, so rounding differences stay near 1e-15; 1e-12 leaves margin for
  ill-scaled parameters but catches any wrong term (an error of a term is O(1e-3) or larger).
* float build: 1e-4 relative. float's epsilon is 6e-8; the trigonometric arguments (|q| up to
  pi, platform position up to 10 m), chains of ~100 operations and the cancellation in the
  Coriolis sums (terms larger than their sum) amplify it: measured up to 1.1e-5 (~180 ulp) on
  the bundled robots at random parameters, so the limit leaves a factor of ~10.
* CasADi (independent derivation) vs generated code: 1e-10 relative, as the issue requires.
* physics identities with central finite differences, step h = 1e-6: truncation O(h^2) = 1e-12
  and rounding O(eps/h) = 1e-10 relative, so 1e-6 is safe and still far below a wrong term.
* energy of the passive dynamics over 1 s with RK4 at 1 ms: the integrator's drift is O(dt^4),
  about 1e-12 relative on the bundled robots; 1e-8 flags a Coriolis matrix that does not
  conserve energy. Real arms with light wrists spin them up faster (a 6-joint URDF arm: 9.7e-8,
  6.1e-9, 3.8e-10, 2.4e-11 at 1, 1/2, 1/4, 1/8 ms): the step is halved, per state, up to four
  times while the drift is above the limit and shrinks as RK4's does (16x a halving; at least
  4x is asked). A wrong Coriolis matrix drifts as much at any step: it fails after one halving.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from amgen.checks.backends import backend, coordinate_rates
from amgen.model.description import RobotDescription
from amgen.model.parameters import resolve_parameters

LIMITS = {
    "double": 1e-12,
    "float": 1e-4,
    "casadi": 1e-10,
    "fd": 1e-6,
    "energy": 1e-8,
    "symmetry": 1e-14,
}


@dataclass(frozen=True)
class CheckResult:
    name: str
    value: float
    limit: float
    passed: bool
    detail: str = ""


def random_parameters(desc: RobotDescription, rng) -> dict:
    """Defaults each scaled by a random factor in [0.5, 1.5]: distinct values catch swapped
    names."""
    values = {}
    for p in desc.parameters:
        if p.is_vector:
            values[p.name] = [float(v * rng.uniform(0.5, 1.5)) for v in p.default]
        else:
            values[p.name] = float(p.default * rng.uniform(0.5, 1.5))
    return resolve_parameters(desc, values)


def random_states(desc: RobotDescription, count: int, rng):
    """q: platform position in [-10, 10] m, angles in [-pi, pi]; mu in [-2, 2]."""
    q = np.concatenate(
        [rng.uniform(-10, 10, (count, 3)), rng.uniform(-np.pi, np.pi, (count, desc.n - 3))], axis=1
    )
    mu = rng.uniform(-2, 2, (count, desc.n))
    return list(zip(q, mu))


def relative_error(a: dict, ref: dict) -> tuple[float, str]:
    """max over quantities of max|a - ref| / max|ref| (absolute where ref is all zero)."""
    worst, where = 0.0, ""
    for key, r in ref.items():
        if key not in a:
            continue
        scale = float(np.max(np.abs(r)))
        err = float(np.max(np.abs(a[key] - r))) / (scale if scale > 0 else 1.0)
        if err > worst:
            worst, where = err, key
    return worst, where


class Verifier:
    """Runs the checks for one robot at ``count`` random states (seeded)."""

    def __init__(self, desc: RobotDescription, count: int = 1000, seed: int = 0):
        self.desc, self.count = desc, count
        rng = np.random.default_rng(seed)
        self.values = random_parameters(desc, rng)
        self.states = random_states(desc, count, rng)
        # commands for the forward dynamics (eq. 49), drawn after the states: same states as before
        self.commands = rng.uniform(-2, 2, (count, desc.n))

    @cached_property
    def reference(self):
        engine = backend("sympy", self.desc, self.values)
        return [engine.evaluate(q, mu, r) for (q, mu), r in zip(self.states, self.commands)]

    def _agreement(self, name, engine, reference, limit):
        worst, where = 0.0, ""
        for (q, mu), r, ref in zip(self.states, self.commands, reference):
            err, key = relative_error(engine.evaluate(q, mu, r), ref)
            if err > worst:
                worst, where = err, key
        return CheckResult(name, worst, limit, worst <= limit, f"worst in {where}" if where else "")

    def backend_agreement(self, name: str, precision: str = "double") -> CheckResult:
        options = {"precision": precision} if name == "c" else {}
        engine = backend(name, self.desc, self.values, **options)
        label = f"{name}{' (float)' if precision == 'float' else ''} vs sympy"
        return self._agreement(label, engine, self.reference, LIMITS[precision])

    def casadi_agreement(self) -> CheckResult:
        generated = backend("python", self.desc, self.values)
        casadi = backend("casadi", self.desc, self.values)
        reference = [casadi.evaluate(q, mu, r) for (q, mu), r in zip(self.states, self.commands)]
        return self._agreement("casadi vs generated python", generated, reference, LIMITS["casadi"])

    # -- physics -------------------------------------------------------------------------------

    @cached_property
    def python(self):
        return backend("python", self.desc, self.values)

    def mass_matrix_symmetric(self) -> CheckResult:
        worst = max(
            float(np.max(np.abs(r["Mbar"] - r["Mbar"].T)) / np.max(np.abs(r["Mbar"])))
            for r in self.reference
        )
        return CheckResult(
            "Mbar symmetric",
            worst,
            LIMITS["symmetry"],
            worst <= LIMITS["symmetry"],
            "max |Mbar - Mbar^T| / max |Mbar|",
        )

    def mass_matrix_positive_definite(self) -> CheckResult:
        ratio = min(
            float(np.min(np.linalg.eigvalsh(r["Mbar"])) / np.max(np.linalg.eigvalsh(r["Mbar"])))
            for r in self.reference
        )
        return CheckResult(
            "Mbar positive definite", ratio, 0.0, ratio > 0.0, "min eig / max eig, must be > 0"
        )

    def _derivative_along(self, function, q, direction, h=1e-6):
        return (function(q + h * direction) - function(q - h * direction)) / (2 * h)

    def skew_symmetry(self) -> CheckResult:
        """Mbar_dot - 2 Cbar skew-symmetric, Mbar_dot by central differences along q_dot."""
        mod, pp = self.python.module, self.python.module.prepare(self.values)
        worst = 0.0
        for q, mu in self.states[:200]:
            qdot = coordinate_rates(q, mu)
            Mdot = self._derivative_along(lambda x: mod.mass_matrix_bar(x, pp), q, qdot)
            N = Mdot - 2 * mod.coriolis_matrix_bar(q, qdot, pp)
            worst = max(worst, float(np.max(np.abs(N + N.T)) / np.max(np.abs(Mdot) + 1e-300)))
        return CheckResult(
            "Mbar_dot - 2 Cbar skew",
            worst,
            LIMITS["fd"],
            worst <= LIMITS["fd"],
            "max |N + N^T| / max |Mbar_dot|",
        )

    def jacobian_finite_differences(self) -> CheckResult:
        """J mu = d/dt xi(q) along q_dot = T mu; and T_dot = d/dt T along the same direction."""
        mod, pp = self.python.module, self.python.module.prepare(self.values)
        worst = 0.0
        for q, mu in self.states[:200]:
            qdot = coordinate_rates(q, mu)
            xi_dot = self._derivative_along(lambda x: mod.task_pose(x, pp), q, qdot)
            T_dot = self._derivative_along(lambda x: mod.velocity_transform(x, pp), q, qdot)
            J_mu = mod.task_jacobian(q, pp) @ mu
            worst = max(
                worst,
                float(np.max(np.abs(J_mu - xi_dot)) / np.max(np.abs(xi_dot))),
                float(
                    np.max(np.abs(mod.velocity_transform_dot(q, mu, pp) - T_dot))
                    / np.max(np.abs(T_dot))
                ),
            )
        return CheckResult(
            "J, T_dot vs finite differences",
            worst,
            LIMITS["fd"],
            worst <= LIMITS["fd"],
            "of xi(q), T(q) along T mu",
        )

    def regressor(self) -> CheckResult:
        """Y(q, mu, mu_dot) theta = M mu_dot + C mu + g (the identification form, eqs. 49-53)."""
        mod, pp = self.python.module, self.python.module.prepare(self.values)
        theta = mod.base_parameters(pp)
        rng = np.random.default_rng(3)
        worst = 0.0
        for q, mu in self.states[:200]:
            mu_dot = rng.uniform(-2, 2, len(mu))
            model = (
                mod.mass_matrix(q, pp) @ mu_dot + mod.coriolis_mu(q, mu, pp) + mod.gravity(q, pp)
            )
            worst = max(
                worst,
                float(
                    np.max(np.abs(mod.regressor(q, mu, mu_dot, pp) @ theta - model))
                    / np.max(np.abs(model))
                ),
            )
        return CheckResult(
            "regressor Y theta = M mu_dot + C mu + g",
            worst,
            LIMITS["double"],
            worst <= LIMITS["double"],
        )

    def energy_conservation(self, space: str) -> CheckResult:
        """Passive dynamics (no gravity, Gb = Gd = 0, Gp = 1) conserve the kinetic energy."""
        desc = self.desc
        passive = dict(
            self.values,
            **{desc.gravity: 0.0, "Gp": [1.0] * desc.n, "Gb": [0.0] * desc.n, "Gd": [0.0] * desc.n},
        )
        mod = self.python.module
        pp = mod.prepare(passive)
        worst, finest = 0.0, ENERGY_STEP
        for q0, mu0 in self.states[:5]:
            if space == "joint":
                x = np.concatenate([q0, coordinate_rates(q0, mu0)])
                energy = lambda x: (
                    0.5 * x[desc.n :] @ mod.mass_matrix_bar(x[: desc.n], pp) @ x[desc.n :]
                )

                def rate(x):
                    q, qd = x[: desc.n], x[desc.n :]
                    return np.concatenate(
                        [
                            qd,
                            np.linalg.solve(
                                mod.mass_matrix_bar(q, pp), -mod.coriolis_bar_qdot(q, qd, pp)
                            ),
                        ]
                    )
            else:
                x = np.concatenate([q0, mu0])
                energy = lambda x: (
                    0.5 * x[desc.n :] @ mod.mass_matrix(x[: desc.n], pp) @ x[desc.n :]
                )

                def rate(x):
                    q, mu = x[: desc.n], x[desc.n :]
                    return np.concatenate(
                        [
                            mod.coordinate_rates(q, mu, pp),
                            np.linalg.solve(mod.mass_matrix(q, pp), -mod.coriolis_mu(q, mu, pp)),
                        ]
                    )

            drift, dt = _energy_drift(rate, energy, x)
            worst, finest = max(worst, drift), min(finest, dt)
        label = (
            "energy conserved (Mbar, Cbar)" if space == "joint" else "energy conserved (M, C, Gp=1)"
        )
        return CheckResult(
            label,
            worst,
            LIMITS["energy"],
            worst <= LIMITS["energy"],
            "relative drift over 1 s, RK4 at 1 ms"
            + (f" (down to {finest * 1e3:g} ms)" if finest < ENERGY_STEP else ""),
        )


ENERGY_STEP = 1e-3  # s, RK4's first step in the energy check, halved up to ENERGY_HALVINGS times
ENERGY_HALVINGS = 4


def _energy_drift(rate, energy, x0) -> tuple[float, float]:
    """Relative drift of ``energy`` over 1 s of RK4 from ``x0``, and the step it was measured at:
    :data:`ENERGY_STEP`, halved while the drift is above the limit and shrinks at least 4x a
    halving (RK4's own O(dt^4) drift shrinks 16x; a model's does not shrink)."""
    e0, previous = energy(x0), np.inf
    for halvings in range(ENERGY_HALVINGS + 1):
        dt, x = ENERGY_STEP / 2**halvings, x0
        for _ in range(1000 * 2**halvings):
            x = _rk4(rate, x, dt)
        drift = abs(energy(x) - e0) / e0
        if drift <= LIMITS["energy"] or drift > previous / 4:
            break
        previous = drift
    return drift, dt


def _rk4(f, x, dt):
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


CHECKS = {
    "python": lambda v: v.backend_agreement("python"),
    "c": lambda v: v.backend_agreement("c"),
    "c-float": lambda v: v.backend_agreement("c", "float"),
    "cpp": lambda v: v.backend_agreement("cpp"),
    "casadi": Verifier.casadi_agreement,
    "symmetry": Verifier.mass_matrix_symmetric,
    "positive-definite": Verifier.mass_matrix_positive_definite,
    "skew": Verifier.skew_symmetry,
    "jacobian": Verifier.jacobian_finite_differences,
    "energy-joint": lambda v: v.energy_conservation("joint"),
    "energy-reference": lambda v: v.energy_conservation("reference"),
    "regressor": Verifier.regressor,
}


def run(desc: RobotDescription, count: int = 1000, seed: int = 0, checks=None) -> list[CheckResult]:
    verifier = Verifier(desc, count, seed)
    return [CHECKS[name](verifier) for name in (checks or CHECKS)]


def format_table(desc: RobotDescription, results, count: int, seed: int) -> str:
    lines = [
        f"amgen verify: robot {desc.name} ({desc.path.name}), {count} random states, random "
        f"parameters, seed {seed}",
        "",
        f"{'check':34} {'value':>10} {'limit':>10}  result  detail",
    ]
    for r in results:
        lines.append(
            f"{r.name:34} {r.value:10.2e} {r.limit:10.1e}  {'ok' if r.passed else 'FAIL':6}  "
            f"{r.detail}"
        )
    failed = sum(not r.passed for r in results)
    lines += ["", f"{len(results) - failed} passed, {failed} failed"]
    return "\n".join(lines)
