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
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "class", "namespace", "template",
    "typename", "this", "new", "delete", "operator", "private", "public", "and", "or", "not",
    "as", "assert", "def", "del", "elif", "except", "from", "global", "import", "in", "is",
    "lambda", "nonlocal", "pass", "raise", "try", "with", "yield", "None", "True", "False",
    "pi", "k", "q", "mu", "qdot", "pp", "out", "math", "np", "Scalar", "Eigen", "std",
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


@dataclass(frozen=True)
class Joint:
    """A revolute joint and the link it moves (all vectors in the frame of that link)."""

    name: str
    axis: tuple[Fraction, Fraction, Fraction]  # direction in the parent link frame, any length > 0
    zero_angle: Term  # rotation angle = q + zero_angle [rad]
    next: Vector3 | None  # offset of the next joint (None on the last joint)
    mass: str  # parameter name of the point mass carried by this link
    mass_offset: Vector3  # position of that mass relative to this joint
    inertia: str  # parameter name: rotational inertia about this joint's own axis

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
    base_mass: str
    base_yaw_inertia: str
    gravity: str
    mount: Vector3
    joints: tuple[Joint, ...]
    end_effector: Vector3
    orientation: tuple[tuple[str, Fraction], ...]  # xi_o = sum(coefficient * coordinate)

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
        raise DescriptionError(spec, "", f"not a file and not a bundled robot ({', '.join(bundled_robots())})")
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
            self.fail(key, f"{value!r} is not a usable name (letters, digits and _, starting with a "
                           "letter; not a C/C++/Python keyword or a name the generated code uses)")
        return value

    # -- sections ---------------------------------------------------------------------------

    def robot(self, data):
        self.table(data, "", required=("robot", "parameters", "base", "arm", "end_effector"))
        head = self.table(data["robot"], "robot", required=("name",), optional=("summary",))
        name = self.identifier(head["name"], "robot.name")
        if name != name.lower():
            self.fail("robot.name", f"must be lower case (it prefixes every C symbol), got {name!r}")
        summary = self.string(head.get("summary", ""), "robot.summary")
        self.parameters(data["parameters"])
        base = self.table(data["base"], "base", required=("mass", "yaw_inertia", "gravity"))
        base_mass = self.scalar_ref(base["mass"], "base.mass", positive=True)
        yaw_inertia = self.scalar_ref(base["yaw_inertia"], "base.yaw_inertia", positive=False)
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
        return RobotDescription(
            name=name, summary=summary, path=self.path, parameters=tuple(self.params.values()),
            base_mass=base_mass, base_yaw_inertia=yaw_inertia, gravity=gravity, mount=mount,
            joints=joints, end_effector=end_effector, orientation=orientation)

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
            self.fail(key, f"missing: the actuator gain {name} (eq. 46) is required, a list of {n} numbers")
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
            self.fail(f"parameters.{name}", f"is a mass ({key}) and must be > 0, got {param.default}")
        if not positive and param.default < 0:
            self.fail(f"parameters.{name}", f"is used as {key} and must be >= 0, got {param.default}")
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
                self.fail(key, f"{value!r} is not a number or a product of parameter names (e.g. \"-l2\", \"0.5*l3\")")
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

    def joints(self, data):
        if not isinstance(data, list) or not data:
            self.fail("arm.joint", "must be a non-empty array of tables ([[arm.joint]])")
        joints, names = [], set()
        for i, spec in enumerate(data):
            key = f"arm.joint[{i}]"
            last = i == len(data) - 1
            self.table(spec, key, required=("name", "axis", "mass", "mass_offset", "inertia"), optional=("zero_angle", "next"))
            if last and "next" in spec:
                self.fail(f"{key}.next", "the last joint has no next joint (use end_effector.offset)")
            if not last and "next" not in spec:
                self.fail(f"{key}.next", "missing required key (the offset of the next joint)")
            name = self.identifier(spec["name"], f"{key}.name")
            if name in names or name in self.params or name in BASE_COORDINATES + BASE_VELOCITIES:
                self.fail(f"{key}.name", f"duplicate name {name!r}")
            if f"{name}_dot" in self.params:
                self.fail(f"{key}.name", f"its velocity name {name}_dot clashes with a parameter")
            names.add(name)
            joints.append(Joint(
                name=name,
                axis=self.axis(spec["axis"], f"{key}.axis"),
                zero_angle=self.angle(spec.get("zero_angle", 0), f"{key}.zero_angle"),
                next=None if last else self.vector(spec["next"], f"{key}.next"),
                mass=self.scalar_ref(spec["mass"], f"{key}.mass", positive=True),
                mass_offset=self.vector(spec["mass_offset"], f"{key}.mass_offset"),
                inertia=self.scalar_ref(spec["inertia"], f"{key}.inertia", positive=False)))
        return tuple(joints)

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
        return tuple((c, Fraction(str(self.number(data[c], f"{key}.{c}")))) for c in coordinates if c in data)

