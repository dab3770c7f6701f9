"""Scenarios: TOML files that set up one closed-loop run of the paper's controller (section 7).

A scenario names the robot, the timing (control period T0, plant substeps per period, duration),
the initial state, the reference (position, trajectory or path: :mod:`amgen.control.references`),
the
gains of the kinematic controller (eqs. 57, 63 and the secondary task of eq. 90), of the dynamic
compensation (eq. 78) and the command limits. The bundled ones in ``scenarios/`` reproduce the
paper's Tables 4, 5 and 6; the format is documented by them and by :func:`load_scenario`.

Nothing in a file is evaluated: angles are numbers or strings like ``"-pi/6"`` or ``"3*pi/4"``
(a regular expression), reference expressions go through the whitelist of
:func:`amgen.control.references.parse_expression`.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from amgen import resources
from amgen.errors import AmgenInputError
from amgen.limits import MAX_SUBSTEPS, check_steps, read_toml
from amgen.model.description import bundled_robots, load_description
from amgen.model.hardware import default_limits
from amgen.model.tomlcheck import ANGLE_HELP, TomlChecker, show
from amgen.runtime import inputs

M = 4  # task dimension: xi = [x_e, y_e, z_e, xi_o]

_SECTIONS = {  # section -> (required keys, optional keys)
    "scenario": (("name", "duration"), ("summary", "robot", "T0", "substeps")),
    "initial": (("q",), ("mu",)),
    "reference": (("kind",), ()),  # the keys under it are checked by make_reference
    "kinematic": (("Gamma", "sigma", "K2", "q_d"), ("damping",)),
    "compensation": (("Omega", "sigma_mu"), ("error",)),
    "limits": (("lower", "upper"), ()),
}
_REQUIRED_SECTIONS = ("scenario", "initial", "reference", "kinematic", "compensation")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A validated scenario. Vectors are tuples of floats; ``reference`` is the [reference]
    table."""

    name: str
    summary: str
    path: Path
    robot: str = "paper"  # a bundled robot name or the absolute path of a description file
    T0: float = 0.1  # control period [s]
    substeps: int = 10  # plant integration steps per control period
    duration: float  # [s]
    q0: tuple[float, ...]  # initial coordinates (n)
    mu0: tuple[float, ...]  # initial velocities (n), zeros: the plant at rest
    reference: dict  # the validated [reference] table, for amgen.control.references.make_reference
    Gamma: tuple[float, ...]  # (m) eq. 57: Gamma(k) = diag(Gamma_i / (sigma_i + |e_i|))
    sigma: tuple[float, ...]  # (m)
    K2: tuple[float, ...]  # (n) eq. 90: mu_0 = K2 tanh([0, 0, 0, 0, q_d - q_arm])
    q_d: tuple[float, ...]  # (n - 4) desired arm joint angles of the secondary task
    Omega: tuple[float, ...]  # (n) eq. 78: Omega(k) = diag(Omega_i / (sigma_mu_i + |mu_err_i|))
    sigma_mu: tuple[float, ...]  # (n)
    current_error: bool = (
        False  # Omega acts on mu_K(k-1) - mu(k) instead of eq. 78's mu_K(k-1) - mu(k-1)
    )
    damping: float = 0.0  # damped least squares lambda (0: the exact right pseudo-inverse)
    lower: tuple[float, ...]  # (n) command saturation limits
    upper: tuple[float, ...]  # (n)

    @property
    def n(self) -> int:
        return len(self.q0)

    def make_reference(self):
        """A fresh reference object for this scenario (errors name this file)."""
        from amgen.control.references import make_reference

        return make_reference(self.reference, f"{self.path}: reference", T0=self.T0)


# --------------------------------------------------------------------------------------------
# Loading


def scenario_id(scenario: Scenario) -> str:
    """The scenario name as a C identifier part (``paper-trajectory`` -> ``paper_trajectory``)."""
    return re.sub(r"[^0-9a-zA-Z_]", "_", scenario.name).lower()


def bundled_scenarios() -> list[tuple[str, str]]:
    """(name, summary) of the scenarios shipped in ``scenarios/``, sorted by name."""
    result = []
    for path in sorted(resources.scenarios().glob("*.toml")):
        try:
            head = tomllib.loads(path.read_text(encoding="utf-8")).get("scenario", {})
            summary = head.get("summary", "") if isinstance(head, dict) else ""
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            summary = ""
        result.append((path.stem, summary if isinstance(summary, str) else ""))
    return sorted(result)


def resolve_scenario(spec: str | Path) -> Path:
    """A bundled scenario name (``paper-position-1``) or a path to a scenario file."""
    path = Path(spec)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise AmgenInputError(f"{path}: no such scenario file")
        return path
    bundled = resources.scenarios() / f"{spec}.toml"
    if not bundled.is_file():
        names = ", ".join(name for name, _ in bundled_scenarios())
        raise AmgenInputError(f"{spec}: not a file and not a bundled scenario ({names})")
    return bundled


def load_scenario(spec: str | Path, n: int | None = None) -> Scenario:
    """Read and validate a scenario for a robot with n coordinates (4 platform + n - 4 joints;
    default: those of the robot the scenario names). A given ``n`` is a robot given in place of
    the scenario's (``--robot``): the scenario's ``robot`` is then kept as written, unresolved.

    Every user error is an :class:`AmgenInputError` naming the file and the key
    (``scenarios/x.toml: kinematic.Gamma: must have 4 entries, got 3``).
    """
    if n is not None and n < M + 1:
        raise ValueError(
            f"n must be at least {M + 1} (4 platform coordinates and one joint), got {n}"
        )
    path = resolve_scenario(spec)
    data = read_toml(path)  # size limit; RecursionError is an input error
    return _Parser(path, n).scenario(data)


class _Parser(TomlChecker):
    """Validation of the TOML tree, one section at a time; every error names its key."""

    def __init__(self, path: Path, n: int | None):
        super().__init__(path)
        self.n = n

    def angle(self, value, key):
        if isinstance(value, str):
            return float(self.pi_multiple(value, key)) * math.pi
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be an angle ({ANGLE_HELP}), got {show(value)}")
        return self.number(value, key)

    def vector(self, value, key, length, what, entry=None, check=None, rule=""):
        """A list of ``length`` entries (``entry(value, key)`` each, default a number)."""
        if not isinstance(value, list):
            self.fail(key, f"must be a list of {length} {what}, got {show(value)}")
        if len(value) != length:
            self.fail(key, f"must have {length} entries ({what}), got {len(value)}")
        entry = entry or self.number
        result = tuple(entry(v, f"{key}[{i}]") for i, v in enumerate(value))
        if check:
            for i, v in enumerate(result):
                if not check(v):
                    self.fail(f"{key}[{i}]", f"must be {rule}, got {v}")
        return result

    def check_reference(self, reference, T0: float) -> None:
        """The [reference] table and its expressions, validated by building the reference
        (SymPy), unless the same table with the same T0 was validated before by the same amgen
        sources (:mod:`amgen.runtime.inputs`: a simulation of a bundled scenario needs no SymPy)."""
        key = inputs.digest("reference table", repr(reference), repr(T0))
        if inputs.lookup("valid-references", key) is None:
            from amgen.control.references import make_reference

            make_reference(reference, f"{self.path}: reference", T0=T0)  # raises if invalid
            inputs.record("valid-references", key, "valid\n")

    def coordinates(self, value, key):
        """n coordinates: positions x, y, z as numbers, the angles (psi, joints) also as strings."""
        if not isinstance(value, list):
            self.fail(
                key,
                f"must be a list of {self.n} coordinates [x, y, z, psi, joints...], got "
                f"{show(value)}",
            )
        if len(value) != self.n:
            self.fail(
                key,
                f"must have {self.n} entries ([x, y, z, psi, {self.n - M} joint angles]), got "
                f"{len(value)}",
            )
        return tuple(
            self.number(v, f"{key}[{i}]") if i < 3 else self.angle(v, f"{key}[{i}]")
            for i, v in enumerate(value)
        )

    # -- the file -----------------------------------------------------------------------------

    def scenario(self, data):
        self.table(data, "", required=_REQUIRED_SECTIONS, optional=("limits",))
        sections = {
            k: self.table(data[k], k, *_SECTIONS[k], closed=(k != "reference")) for k in data
        }

        head = sections["scenario"]
        name = self.string(head["name"], "scenario.name")
        if not name.strip():
            self.fail("scenario.name", "must not be empty")
        summary = self.string(head.get("summary", ""), "scenario.summary")
        if self.n is None:  # the robot the scenario names, and its size
            robot = self.robot(head.get("robot", "paper"), "scenario.robot")
            self.n = load_description(robot).n
        else:  # a robot given with the scenario (--robot) replaces it: the name need not resolve
            robot = self.string(head.get("robot", "paper"), "scenario.robot")
        n, m = self.n, M
        T0 = self.number(head.get("T0", 0.1), "scenario.T0")
        if T0 <= 0:
            self.fail("scenario.T0", f"must be > 0, got {T0}")
        substeps = head.get("substeps", 10)
        if isinstance(substeps, bool) or not isinstance(substeps, int):
            self.fail("scenario.substeps", f"must be an integer, got {show(substeps)}")
        if substeps < 1:
            self.fail("scenario.substeps", f"must be >= 1, got {substeps}")
        if substeps > MAX_SUBSTEPS:
            self.fail("scenario.substeps", f"must be <= {MAX_SUBSTEPS} (the limit), got {substeps}")
        duration = self.number(head["duration"], "scenario.duration")
        if duration <= 0:
            self.fail("scenario.duration", f"must be > 0, got {duration}")
        # the number of steps is checked before anything is allocated (amgen.limits.MAX_STEPS)
        check_steps(f"{self.path}: scenario.duration", duration, T0, substeps)

        initial = sections["initial"]
        q0 = self.coordinates(initial["q"], "initial.q")
        mu0 = (
            self.vector(initial["mu"], "initial.mu", n, "velocities")
            if "mu" in initial
            else (0.0,) * n
        )

        reference = sections["reference"]
        self.check_reference(reference, T0)

        kin = sections["kinematic"]
        positive = {"check": lambda v: v > 0, "rule": "> 0"}
        Gamma = self.vector(kin["Gamma"], "kinematic.Gamma", m, "task gains", **positive)
        sigma = self.vector(kin["sigma"], "kinematic.sigma", m, "task saturation rates", **positive)
        for i in range(m):
            if T0 * Gamma[i] / sigma[i] >= 1:
                self.fail(
                    f"kinematic.Gamma[{i}]",
                    f"T0 * Gamma_i / sigma_i = {T0 * Gamma[i] / sigma[i]:g} must be < 1 "
                    "for the error to converge (eq. 66: 0 < T0 Gamma_ii < 1)",
                )
        K2 = self.vector(
            kin["K2"],
            "kinematic.K2",
            n,
            "secondary-task gains",
            check=lambda v: v >= 0,
            rule=">= 0",
        )
        q_d = self.vector(
            kin["q_d"], "kinematic.q_d", n - M, "desired joint angles", entry=self.angle
        )
        damping = self.number(kin.get("damping", 0.0), "kinematic.damping")
        if damping < 0:
            self.fail("kinematic.damping", f"must be >= 0, got {damping}")

        comp = sections["compensation"]
        Omega = self.vector(
            comp["Omega"],
            "compensation.Omega",
            n,
            "velocity-error gains",
            check=lambda v: 0 <= v < 1,
            rule="in [0, 1)",
        )
        sigma_mu = self.vector(
            comp["sigma_mu"], "compensation.sigma_mu", n, "velocity saturation rates", **positive
        )
        error = self.string(comp.get("error", "previous"), "compensation.error")
        if error not in ("previous", "current"):
            self.fail(
                "compensation.error",
                f'must be "previous" (eq. 78 as printed) or "current", got {error!r}',
            )

        lower, upper = default_limits(n)
        if "limits" in sections:
            lim = sections["limits"]
            lower = self.vector(lim["lower"], "limits.lower", n, "lower command limits")
            upper = self.vector(lim["upper"], "limits.upper", n, "upper command limits")
            for i in range(n):
                if not lower[i] < upper[i]:
                    self.fail(
                        f"limits.lower[{i}]",
                        f"must be < limits.upper[{i}], got {lower[i]} >= {upper[i]}",
                    )

        return Scenario(
            name=name,
            summary=summary,
            path=self.path,
            robot=robot,
            T0=T0,
            substeps=substeps,
            duration=duration,
            q0=q0,
            mu0=mu0,
            reference=_copy(reference),
            Gamma=Gamma,
            sigma=sigma,
            K2=K2,
            q_d=q_d,
            Omega=Omega,
            sigma_mu=sigma_mu,
            current_error=error == "current",
            damping=damping,
            lower=lower,
            upper=upper,
        )

    def robot(self, value, key):
        """A bundled robot name, or a description file (relative to the scenario's folder)."""
        self.string(value, key)
        if value in bundled_robots():
            return value
        candidate = Path(value)
        if not candidate.is_absolute():
            candidate = self.path.parent / candidate
        if candidate.suffix != ".toml" or not candidate.is_file():
            self.fail(
                key,
                f"{value!r} is neither a bundled robot ({', '.join(bundled_robots())}) "
                "nor a robot description file (.toml, relative to this scenario's folder)",
            )
        return str(candidate.resolve())


def _copy(value):
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value
