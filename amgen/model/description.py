"""Robot descriptions: TOML files that give the *structure* of an aerial manipulator.

A description names the floating base (a multirotor with position x, y, z and yaw psi, commanded
by the body-frame velocities v_f, v_l, v_e, omega; pitch and roll neglected as in the paper's
Remark 1) and a serial arm of revolute joints. Numbers (masses, lengths, inertias, gravity and
the actuator gains Gp, Gb, Gd of eq. 46) are *parameters*: symbols with a default value, so that
changing a number needs no regeneration. The format is documented in README.md.

Nothing in a file is evaluated: vector entries are numbers or products of a sign, numbers and
declared parameter names (``"-l2"``, ``"0.5*l3"``), parsed by a small regular grammar.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from amgen import resources
from amgen.errors import DescriptionError
from amgen.model.tomlcheck import NUMBER, TomlChecker, show

BASE_COORDINATES = ("x", "y", "z", "psi")
BASE_VELOCITIES = ("v_f", "v_l", "v_e", "omega")
GAIN_NAMES = ("Gp", "Gb", "Gd")

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_FACTOR = re.compile(rf"\s*(?:(?P<num>{NUMBER})|(?P<name>[A-Za-z][A-Za-z0-9_]*))\s*\Z")
_RESERVED = {
    # C99 and C++ keywords, Python keywords and names the generated code uses itself.
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "class",
    "namespace",
    "template",
    "typename",
    "this",
    "new",
    "delete",
    "operator",
    "private",
    "public",
    "and",
    "or",
    "not",
    "as",
    "assert",
    "def",
    "del",
    "elif",
    "except",
    "from",
    "global",
    "import",
    "in",
    "is",
    "lambda",
    "nonlocal",
    "pass",
    "raise",
    "try",
    "with",
    "yield",
    "None",
    "True",
    "False",
    "pi",
    "k",
    "q",
    "mu",
    "qdot",
    "pp",
    "out",
    "math",
    "np",
    "Scalar",
    "Eigen",
    "std",
}


@dataclass(frozen=True)
class Parameter:
    """A named model parameter: a scalar or (for the gains) a vector with one entry per velocity."""

    name: str
    default: float | tuple[float, ...]
    unit: str = ""
    doc: str = ""

    @property
    def is_vector(self) -> bool:
        return isinstance(self.default, tuple)


@dataclass(frozen=True)
class Term:
    """A product ``coefficient * factor_1 * factor_2 * ...`` of a number and parameter names."""

    coefficient: Fraction
    factors: tuple[str, ...] = ()


Vector3 = tuple[Term, Term, Term]
ZERO = Term(Fraction(0))
INERTIA_ENTRIES = ("xx", "yy", "zz", "xy", "xz", "yz")


@dataclass(frozen=True)
class Body:
    """A rigid body: mass, centre of mass and inertia tensor about the centre of mass.

    ``com`` and ``inertia`` are in the frame of the link that carries the body; ``inertia`` lists
    the six entries ``Ixx, Iyy, Izz, Ixy, Ixz, Iyz`` of the symmetric 3x3 tensor (URDF's order,
    ``Ixy`` = the (0, 1) entry). Kinetic energy ``1/2 m |v_c|^2 + 1/2 omega^T R I R^T omega``.
    """

    mass: str
    com: Vector3
    inertia: tuple[Term, Term, Term, Term, Term, Term]


@dataclass(frozen=True)
class Joint:
    """A revolute joint and the link it moves (all vectors in the frame of that link)."""

    name: str
    axis: tuple[Fraction, Fraction, Fraction]  # direction in the joint frame, any length > 0
    zero_angle: Term  # rotation angle = q + zero_angle [rad]
    next: Vector3 | None  # offset of the next joint (None on the last joint)
    mass: str | None  # parameter name of the point mass carried by this link (or None)
    mass_offset: Vector3 | None  # position of that mass relative to this joint
    inertia: str | None  # parameter name: rotational inertia about this joint's own axis
    # fixed rotation Rz(yaw) Ry(pitch) Rx(roll) from the parent link frame to the joint frame,
    # applied before the rotation about ``axis`` (URDF's <origin rpy>); angles in rad
    rpy: tuple[Term, Term, Term] = (ZERO, ZERO, ZERO)
    body: Body | None = None  # a rigid body carried by this link, besides or instead of the mass

    @property
    def velocity(self) -> str:
        return f"{self.name}_dot"


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description (structure plus parameter defaults)."""

    name: str
    summary: str
    path: Path
    parameters: tuple[Parameter, ...]
    base_mass: str | None  # point mass at the platform origin (or None: a body only)
    base_yaw_inertia: str | None
    gravity: str
    mount: Vector3
    joints: tuple[Joint, ...]
    end_effector: Vector3
    orientation: tuple[tuple[str, Fraction], ...]  # xi_o = sum(coefficient * coordinate)
    base_body: Body | None = None  # the platform as a rigid body (its yaw rotation only, Remark 1)

    def bodies(self) -> tuple[tuple[int, Body], ...]:
        """``(link, body)`` for every rigid body: link 0 is the platform, i the link of joint i."""
        out = [(0, self.base_body)] if self.base_body else []
        return tuple(out + [(i, j.body) for i, j in enumerate(self.joints, 1) if j.body])

    def mass_parameters(self) -> list[str]:
        """Names of every mass parameter (point masses and bodies)."""
        names = [self.base_mass] + [j.mass for j in self.joints]
        names += [b.mass for _, b in self.bodies()]
        return [n for n in names if n is not None]

    def inertia_parameters(self) -> list[str]:
        """Names of every parameter in an inertia (axial inertias and body tensor entries)."""
        names = [self.base_yaw_inertia] + [j.inertia for j in self.joints]
        names += [f for _, b in self.bodies() for t in b.inertia for f in t.factors]
        return list(dict.fromkeys(n for n in names if n is not None))

    def product_of_inertia_parameters(self) -> set[str]:
        """Parameters in an off-diagonal tensor entry (of either sign)."""
        return {f for _, b in self.bodies() for t in b.inertia[3:] for f in t.factors}

    @property
    def coordinates(self) -> tuple[str, ...]:
        return BASE_COORDINATES + tuple(j.name for j in self.joints)

    @property
    def velocities(self) -> tuple[str, ...]:
        return BASE_VELOCITIES + tuple(j.velocity for j in self.joints)

    @property
    def n(self) -> int:
        return len(self.coordinates)

    def parameter(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)

    def defaults(self) -> dict:
        return {p.name: (list(p.default) if p.is_vector else p.default) for p in self.parameters}


# --------------------------------------------------------------------------------------------
# Loading


def bundled_robots() -> list[str]:
    """Names of the robot descriptions shipped in ``robots/``."""
    return sorted(p.stem for p in resources.robots().glob("*.toml"))


def resolve_robot(spec: str | None) -> Path:
    """A bundled robot name (``paper``) or a path to a description file; default ``paper``."""
    spec = spec or "paper"
    path = Path(spec)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise DescriptionError(path, "", "no such robot description file")
        return path
    bundled = resources.robots() / f"{spec}.toml"
    if not bundled.is_file():
        raise DescriptionError(
            spec, "", f"not a file and not a bundled robot ({', '.join(bundled_robots())})"
        )
    return bundled


def load_description(spec: str | Path | None = None) -> RobotDescription:
    """Read and validate a description; raise :class:`DescriptionError` naming file and key."""
    path = resolve_robot(str(spec) if spec is not None else None)
    from amgen.limits import read_toml

    data = read_toml(path, DescriptionError)  # size limit; RecursionError is an input error
    return _Parser(path).robot(data)


class _Parser(TomlChecker):
    """Validation of the TOML tree, one section at a time; every error names its key."""

    error = DescriptionError

    def __init__(self, path: Path):
        super().__init__(path)
        self.params: dict[str, Parameter] = {}
        self.used: set[str] = set()

    def identifier(self, value, key):
        self.string(value, key)
        if not _IDENTIFIER.match(value) or value.startswith("am_") or value in _RESERVED:
            self.fail(
                key,
                f"{value!r} is not a usable name (letters, digits and _, starting with a "
                "letter; not a C/C++/Python keyword or a name the generated code uses)",
            )
        return value

    # -- sections ---------------------------------------------------------------------------

    def robot(self, data):
        self.table(data, "", required=("robot", "parameters", "base", "arm", "end_effector"))
        head = self.table(data["robot"], "robot", required=("name",), optional=("summary",))
        name = self.identifier(head["name"], "robot.name")
        if name != name.lower():
            self.fail(
                "robot.name", f"must be lower case (it prefixes every C symbol), got {name!r}"
            )
        summary = self.string(head.get("summary", ""), "robot.summary")
        self.parameters(data["parameters"])
        base = self.table(
            data["base"], "base", required=("gravity",), optional=("mass", "yaw_inertia", "body")
        )
        base_body = self.body(base["body"], "base.body") if "body" in base else None
        if base_body is None or "mass" in base or "yaw_inertia" in base:
            for key in ("mass", "yaw_inertia"):
                if key not in base:
                    self.fail(f"base.{key}", "missing required key (or give only base.body)")
            base_mass = self.scalar_ref(base["mass"], "base.mass", positive=True)
            yaw_inertia = self.scalar_ref(base["yaw_inertia"], "base.yaw_inertia", positive=False)
        else:
            base_mass = yaw_inertia = None
        gravity = self.scalar_ref(base["gravity"], "base.gravity", positive=False)
        arm = self.table(data["arm"], "arm", required=("mount", "joint"))
        mount = self.vector(arm["mount"], "arm.mount")
        joints = self.joints(arm["joint"])
        ee = self.table(data["end_effector"], "end_effector", required=("offset", "orientation"))
        end_effector = self.vector(ee["offset"], "end_effector.offset")
        coordinates = BASE_COORDINATES + tuple(j.name for j in joints)
        orientation = self.orientation(ee["orientation"], coordinates)
        n = len(coordinates)
        for gain in GAIN_NAMES:
            self.gain(gain, n)
        unused = sorted(set(self.params) - self.used)
        if unused:
            self.fail(f"parameters.{unused[0]}", "declared but never used by the robot")
        desc = RobotDescription(
            name=name,
            summary=summary,
            path=self.path,
            parameters=tuple(self.params.values()),
            base_mass=base_mass,
            base_yaw_inertia=yaw_inertia,
            gravity=gravity,
            mount=mount,
            joints=joints,
            end_effector=end_effector,
            orientation=orientation,
            base_body=base_body,
        )
        masses = desc.mass_parameters()
        twice = sorted({m for m in masses if masses.count(m) > 1})
        if twice:
            self.fail(f"parameters.{twice[0]}", "is the mass of more than one point mass or body")
        return desc

    def parameters(self, data):
        self.table(data, "parameters", optional=tuple(data) if isinstance(data, dict) else ())
        for name, spec in data.items():
            key = f"parameters.{name}"
            self.identifier(name, key)
            if name in BASE_COORDINATES + BASE_VELOCITIES:
                self.fail(key, f"{name!r} is a base coordinate or velocity name")
            if re.fullmatch(r"G[pbd]_\d+", name):
                self.fail(key, f"{name!r} is reserved for the entries of the gains Gp, Gb, Gd")
            if isinstance(spec, dict):
                self.table(spec, key, required=("value",), optional=("unit", "doc"))
                value, unit, doc = spec["value"], spec.get("unit", ""), spec.get("doc", "")
                self.string(unit, f"{key}.unit")
                self.string(doc, f"{key}.doc")
            else:
                value, unit, doc = spec, "", ""
            if isinstance(value, list):
                default = tuple(self.number(v, f"{key}.value[{i}]") for i, v in enumerate(value))
                if name not in GAIN_NAMES:
                    self.fail(key, "only the gains Gp, Gb, Gd may be lists")
            else:
                default = self.number(value, f"{key}.value" if isinstance(spec, dict) else key)
                if name in GAIN_NAMES:
                    self.fail(key, f"{name} must be a list with one entry per velocity")
            self.params[name] = Parameter(name, default, unit, doc)

    def gain(self, name, n):
        key = f"parameters.{name}"
        if name not in self.params:
            self.fail(
                key,
                f"missing: the actuator gain {name} (eq. 46) is required, a list of {n} numbers",
            )
        values = self.params[name].default
        if len(values) != n:
            self.fail(key, f"must have {n} entries (one per velocity), got {len(values)}")
        for i, v in enumerate(values):
            if (name == "Gp" and v <= 0) or v < 0:
                self.fail(f"{key}[{i}]", f"must be {'> 0' if name == 'Gp' else '>= 0'}, got {v}")
        self.used.add(name)

    def scalar_ref(self, value, key, positive):
        name = self.string(value, key)
        if name not in self.params:
            self.fail(key, f"unknown parameter {name!r}")
        param = self.params[name]
        if param.is_vector:
            self.fail(key, f"parameter {name!r} is a list; a scalar is needed here")
        if positive and param.default <= 0:
            self.fail(
                f"parameters.{name}", f"is a mass ({key}) and must be > 0, got {param.default}"
            )
        if not positive and param.default < 0:
            self.fail(
                f"parameters.{name}", f"is used as {key} and must be >= 0, got {param.default}"
            )
        self.used.add(name)
        return name

    def term(self, value, key):
        if isinstance(value, bool):
            self.fail(key, f"must be a number or a product of parameter names, got {show(value)}")
        if isinstance(value, (int, float)):
            return Term(Fraction(str(self.number(value, key))))
        text = self.string(value, key).strip()
        sign = Fraction(1)
        if text[:1] in "+-":
            sign, text = (Fraction(-1) if text[0] == "-" else sign), text[1:]
        coefficient, factors = sign, []
        for part in text.split("*"):
            m = _FACTOR.match(part)
            if not m:
                self.fail(
                    key,
                    f"{value!r} is not a number or a product of parameter names "
                    '(e.g. "-l2", "0.5*l3")',
                )
            if m["num"]:
                coefficient *= Fraction(m["num"])
            else:
                ref = m["name"]
                if ref not in self.params or self.params[ref].is_vector:
                    self.fail(key, f"unknown scalar parameter {ref!r} in {value!r}")
                self.used.add(ref)
                factors.append(ref)
        return Term(coefficient, tuple(sorted(factors)))

    def vector(self, value, key):
        if not isinstance(value, list) or len(value) != 3:
            self.fail(key, f"must be a list of 3 entries, got {show(value)}")
        return tuple(self.term(v, f"{key}[{i}]") for i, v in enumerate(value))

    def angle(self, value, key):
        if isinstance(value, str):
            return Term(self.pi_multiple(value, key), ("pi",))
        return Term(Fraction(str(self.number(value, key))))

    def body(self, spec, key):
        """A rigid body table ``{ mass, com, inertia = [xx, yy, zz, xy, xz, yz] }``."""
        self.table(spec, key, required=("mass", "com", "inertia"))
        mass = self.scalar_ref(spec["mass"], f"{key}.mass", positive=True)
        com = self.vector(spec["com"], f"{key}.com")
        value = spec["inertia"]
        if not isinstance(value, list) or len(value) != 6:
            self.fail(
                f"{key}.inertia",
                f"must be a list of 6 entries [xx, yy, zz, xy, xz, yz], got {show(value)}",
            )
        inertia = tuple(self.term(v, f"{key}.inertia[{i}]") for i, v in enumerate(value))
        self.check_tensor(inertia, f"{key}.inertia")
        return Body(mass, com, inertia)

    def default_value(self, term: Term) -> float:
        value = float(term.coefficient)
        for name in term.factors:
            value *= self.params[name].default
        return value

    def check_tensor(self, inertia, key):
        """At the default values: a symmetric positive semi-definite tensor (its eigenvalues >= 0
        up to 1e-12 of its trace), i.e. a possible rotational inertia."""
        xx, yy, zz, xy, xz, yz = (self.default_value(t) for t in inertia)
        lowest = indefinite_inertia([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if lowest is not None:
            self.fail(
                key,
                f"is not positive semi-definite at the default values "
                f"(smallest eigenvalue {lowest:.6g})",
            )

    def joints(self, data):
        if not isinstance(data, list) or not data:
            self.fail("arm.joint", "must be a non-empty array of tables ([[arm.joint]])")
        joints, names = [], set()
        for i, spec in enumerate(data):
            key = f"arm.joint[{i}]"
            last = i == len(data) - 1
            point = ("mass", "mass_offset", "inertia")
            self.table(
                spec,
                key,
                required=("name", "axis"),
                optional=point + ("zero_angle", "next", "rpy", "body"),
            )
            if "body" not in spec or any(k in spec for k in point):
                for k in point:
                    if k not in spec:
                        self.fail(f"{key}.{k}", "missing required key (or give only a body)")
            if last and "next" in spec:
                self.fail(
                    f"{key}.next", "the last joint has no next joint (use end_effector.offset)"
                )
            if not last and "next" not in spec:
                self.fail(f"{key}.next", "missing required key (the offset of the next joint)")
            name = self.identifier(spec["name"], f"{key}.name")
            if name in names or name in self.params or name in BASE_COORDINATES + BASE_VELOCITIES:
                self.fail(f"{key}.name", f"duplicate name {name!r}")
            if f"{name}_dot" in self.params:
                self.fail(f"{key}.name", f"its velocity name {name}_dot clashes with a parameter")
            names.add(name)
            has_point = "mass" in spec
            joints.append(
                Joint(
                    name=name,
                    axis=self.axis(spec["axis"], f"{key}.axis"),
                    zero_angle=self.angle(spec.get("zero_angle", 0), f"{key}.zero_angle"),
                    next=None if last else self.vector(spec["next"], f"{key}.next"),
                    mass=(
                        self.scalar_ref(spec["mass"], f"{key}.mass", positive=True)
                        if has_point
                        else None
                    ),
                    mass_offset=(
                        self.vector(spec["mass_offset"], f"{key}.mass_offset")
                        if has_point
                        else None
                    ),
                    inertia=(
                        self.scalar_ref(spec["inertia"], f"{key}.inertia", positive=False)
                        if has_point
                        else None
                    ),
                    rpy=self.rpy(spec.get("rpy", [0, 0, 0]), f"{key}.rpy"),
                    body=self.body(spec["body"], f"{key}.body") if "body" in spec else None,
                )
            )
        return tuple(joints)

    def rpy(self, value, key):
        if not isinstance(value, list) or len(value) != 3:
            self.fail(key, f"must be a list of 3 angles [roll, pitch, yaw], got {show(value)}")
        return tuple(self.angle(v, f"{key}[{i}]") for i, v in enumerate(value))

    def axis(self, value, key):
        if not isinstance(value, list) or len(value) != 3:
            self.fail(key, f"must be a list of 3 numbers, got {show(value)}")
        axis = tuple(Fraction(str(self.number(v, f"{key}[{i}]"))) for i, v in enumerate(value))
        if all(a == 0 for a in axis):
            self.fail(key, "must not be the zero vector (it is a rotation axis)")
        return axis

    def orientation(self, data, coordinates):
        key = "end_effector.orientation"
        self.table(data, key, optional=coordinates)
        if not data:
            self.fail(key, "must name at least one coordinate, e.g. { psi = 1, q1 = 1 }")
        return tuple(
            (c, Fraction(str(self.number(data[c], f"{key}.{c}")))) for c in coordinates if c in data
        )


def indefinite_inertia(tensor) -> float | None:
    """The smallest eigenvalue of a symmetric 3x3 ``tensor`` if it is no possible rotational
    inertia (below -1e-12 of its trace: not positive semi-definite), else None."""
    lowest = min(_symmetric_eigenvalues(tensor))
    scale = abs(tensor[0][0]) + abs(tensor[1][1]) + abs(tensor[2][2])
    return lowest if lowest < -1e-12 * max(scale, 1e-300) else None


def _symmetric_eigenvalues(a) -> list[float]:
    """Eigenvalues of a symmetric 3x3 matrix (closed form, no numpy import at load time), of the
    matrix scaled to entries of at most 1 (no square overflows: a float's ``**`` raises)."""
    scale = max(abs(v) for row in a for v in row)
    if scale == 0 or not math.isfinite(scale):
        return [a[0][0], a[1][1], a[2][2]]
    return [scale * e for e in _unit_symmetric_eigenvalues([[v / scale for v in r] for r in a])]


def _unit_symmetric_eigenvalues(a) -> list[float]:
    p1 = a[0][1] ** 2 + a[0][2] ** 2 + a[1][2] ** 2
    trace = a[0][0] + a[1][1] + a[2][2]
    if p1 == 0:
        return [a[0][0], a[1][1], a[2][2]]
    q = trace / 3
    p2 = sum((a[i][i] - q) ** 2 for i in range(3)) + 2 * p1
    p = math.sqrt(p2 / 6)
    b = [[(a[i][j] - (q if i == j else 0)) / p for j in range(3)] for i in range(3)]
    det = (
        b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0])
    )
    phi = math.acos(max(-1.0, min(1.0, det / 2))) / 3
    largest = q + 2 * p * math.cos(phi)
    smallest = q + 2 * p * math.cos(phi + 2 * math.pi / 3)
    return [largest, smallest, trace - largest - smallest]
