"""``amgen import-urdf``: a robot description from a URDF file.

The URDF is read by ``yourdfpy`` (no XML handling here). Between ``--base`` (usually the URDF's
root link) and ``--tip``:

* the base link, with every link fixed to it, is the platform: one rigid body (mass, centre of
  mass and inertia tensor about it, in the base link's frame), of which the platform's yaw-only
  rotation (Remark 1) sees what it sees. A base below the root (an arm taken from a larger robot)
  takes the links fixed above it too, up to the first movable joint above it;
* each revolute or continuous joint on the path is an arm joint; its child link, with every link
  fixed to it, is one rigid body in that link's frame;
* fixed joints are merged exactly: masses added, centres of mass averaged, tensors rotated into
  the common frame and moved to the common centre of mass (parallel-axis theorem); their origins
  compose into the next joint's offset (``mount``, ``next``) and fixed rotation (``rpy``);
* the tip link's origin is the end-effector.

Every number becomes a named parameter with the URDF's value as default, except exact zeros
(structure: a zero offset or product of inertia creates no term). Rotations (joint ``rpy`` and
axes) are structure. Prismatic, planar and floating joints on the path and closed chains are
errors; links on other branches are dropped with a warning that names them.

Snapping (on by default, ``--no-snap`` turns it off): URDF files round their numbers
(``1.5708`` for pi/2), and a rounded right angle leaves ``cos(1.5708) = -3.7e-6`` terms in the
generated code. Within the tolerances below values are replaced by their exact intent, and each
replacement is reported:

* angles (``rpy``) within ``ANGLE_TOLERANCE`` (``--angle-tolerance``) of a multiple of pi/2 ->
  that multiple (one within ``NEAR_RIGHT_ANGLE`` but not snapped is named in a warning);
* axis components (of the unit axis) within ``AXIS_TOLERANCE`` of 0 or +-1 -> 0 or +-1;
* lengths (joint ``xyz``, centres of mass) within ``LENGTH_TOLERANCE`` of 0 -> 0;
* products of inertia within ``INERTIA_TOLERANCE`` times the link's trace (at least its mass
  times ``LENGTH_TOLERANCE`` squared) of 0 -> 0, where the tensor stays positive semi-definite.
"""

from __future__ import annotations

import logging
import math
import re
import warnings
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from amgen.errors import FileError

ANGLE_TOLERANCE = 1e-4  # rad: covers 4-5 significant digits (1.5708 - pi/2 = 3.7e-6)
# rad: an angle this close to a multiple of pi/2 but not snapped is named in a warning
# (tiago_pro.urdf writes pi as 3.14, 1.6e-3 rad off; kept, it made a derivation of many GB)
NEAR_RIGHT_ANGLE = 1e-2
AXIS_TOLERANCE = 1e-6
LENGTH_TOLERANCE = 1e-6  # m: a micrometre, below any CAD model's meaning
INERTIA_TOLERANCE = 1e-6  # relative to the link's trace Ixx + Iyy + Izz
MOVABLE = ("revolute", "continuous")

# Gains of the generated model (eq. 46), the reasoning of robots/arm4dof.toml: unity static gain
# Gb = Gp, time constants Gd / Gb of 1.5 s horizontal, 0.25 s vertical, 0.15 s yaw, 0.1 s joints.
_GP = (1e4, 1e4, 1e4, 100.0)
_GD = (1.5e4, 1.5e4, 2.5e3, 15.0)
_GP_JOINT, _GD_JOINT = 1e3, 100.0


def _matmul(a, b) -> np.ndarray:
    """``a @ b`` (matrices, or a matrix and a vector), each entry the exactly rounded sum of its
    products (``math.fsum``): the same bits on every machine. BLAS, which numpy's ``@`` calls,
    picks its kernels by CPU and orders and fuses their multiply-adds differently, and the
    importer's numbers are written into the description."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    columns = b[:, None] if b.ndim == 1 else b
    out = np.array(
        [[math.fsum(a[i] * columns[:, j]) for j in range(columns.shape[1])] for i in range(len(a))]
    )
    return out[:, 0] if b.ndim == 1 else out


class UrdfError(FileError):
    """An unusable URDF file or import option."""


@dataclass
class _Angle:
    """An angle, exact (``quarter`` = its multiple of pi/2) when snapped or exactly zero."""

    value: float
    quarter: int | None = None

    def cos_sin(self) -> tuple[float, float]:
        if self.quarter is not None:
            return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[self.quarter % 4]
        return math.cos(self.value), math.sin(self.value)

    def text(self) -> str:
        if self.quarter is None:
            return _number(self.value)
        if self.quarter == 0:
            return "0"
        half = Fraction(self.quarter, 2)
        num = "" if abs(half.numerator) == 1 else f"{abs(half.numerator)}*"
        den = "" if half.denominator == 1 else f"/{half.denominator}"
        return f'"{"-" if half < 0 else ""}{num}pi{den}"'


@dataclass
class _Body:
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    links: list[str] = field(default_factory=list)

    def add(self, mass, com, inertia, link):
        """Merge a body (centre of mass and tensor about it already in this body's frame)."""
        self.links.append(link)
        if mass == 0:
            return
        if self.mass == 0:  # the first body with a mass: its numbers unchanged
            self.mass, self.com, self.inertia = mass, com, inertia
            return
        total = self.mass + mass
        c = (self.mass * self.com + mass * com) / total
        inertia_about_c = np.zeros((3, 3))
        for m, r, tensor in ((self.mass, self.com, self.inertia), (mass, com, inertia)):
            d = r - c
            inertia_about_c += tensor + m * (math.fsum(d * d) * np.eye(3) - np.outer(d, d))
        self.mass, self.com, self.inertia = total, c, inertia_about_c


@dataclass
class ImportResult:
    text: str  # the description (TOML)
    snapped: list[str]  # "key: value -> value" for every snapped number
    warnings: list[str]
    dropped: list[str]  # the links left out (off the base-to-tip path), sorted


def _number(value: float) -> str:
    value = float(value)
    if value == 0:
        return "0"
    if value == int(value) and abs(value) < 1e15:
        return f"{int(value)}.0"
    return repr(value)


def _axis_number(value: float) -> str:
    return str(int(value)) if value == int(value) else repr(float(value))


class _Importer:
    def __init__(self, path: Path, snap: bool, angle_tolerance: float = ANGLE_TOLERANCE):
        self.path, self.snap, self.angle_tolerance = path, snap, angle_tolerance
        self.snapped: list[str] = []
        self.warnings: list[str] = []

    def fail(self, key, problem):
        raise UrdfError(self.path, key, problem)

    # -- snapping ---------------------------------------------------------------------------

    def angle(self, value: float, key: str) -> _Angle:
        value = float(value)
        quarter = round(value / (math.pi / 2))
        if value == 0:
            return _Angle(0.0, 0)
        off = abs(value - quarter * math.pi / 2)
        exact = _Angle(quarter * math.pi / 2, quarter)
        if self.snap and off <= self.angle_tolerance:
            if value != exact.value:
                self.snapped.append(f"{key}: {value!r} -> {exact.text().strip(chr(34))}")
            return exact
        if self.snap and off <= NEAR_RIGHT_ANGLE:
            self.warnings.append(self._near_miss(key, value, off, exact.text().strip(chr(34))))
        return _Angle(value)

    def _near_miss(self, key: str, value: float, off: float, meant: str) -> str:
        wide_enough = 2 * float(f"{off:.1e}")  # above off, two digits
        return (
            f"{key}: {value!r} is {off:.2g} rad from {meant}, beyond the snapping tolerance of "
            f"{self.angle_tolerance:g} rad: kept as it is, every term after it is a sum (a much "
            f"larger derivation). If it means {meant}, import with --angle-tolerance "
            f"{wide_enough:.2g}"
        )

    def length(self, value: float, key: str) -> float:
        value = float(value)
        if value != 0 and self.snap and abs(value) <= LENGTH_TOLERANCE:
            self.snapped.append(f"{key}: {value!r} -> 0")
            return 0.0
        return value + 0.0  # no -0.0

    def axis(self, values, key: str) -> np.ndarray:
        a = np.asarray(values, float)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
            self.fail(key, f"not a usable rotation axis: {list(a)}")
        unit = a / np.linalg.norm(a)
        out = []
        for i, v in enumerate(unit):
            target = float(round(v))
            if self.snap and v != target and abs(v - target) <= AXIS_TOLERANCE:
                self.snapped.append(f"{key}[{i}]: {float(v)!r} -> {target:g}")
                v = target
            out.append(float(v) + 0.0)
        return np.array(out) if self.snap else a

    def inertia(self, tensor: np.ndarray, key: str, mass: float) -> np.ndarray:
        """The link's tensor, its products of inertia snapped if that leaves it a possible
        inertia (as it is if only the unsnapped one is); an error if neither is."""
        from amgen.model.description import indefinite_inertia

        tensor = np.array(tensor, float)
        if tensor.shape != (3, 3) or not np.all(np.isfinite(tensor)):
            self.fail(key, "must be six finite numbers (ixx, ixy, ixz, iyy, iyz, izz)")
        snapped, notes = _snapped_products(tensor, key, mass)
        if self.snap:
            for candidate, replaced in ((snapped, notes), (tensor, [])):
                if indefinite_inertia(candidate.tolist()) is None:
                    self.snapped += replaced
                    return candidate
        lowest = indefinite_inertia(tensor.tolist())
        if lowest is None:
            return tensor
        hint = ""
        if not self.snap and indefinite_inertia(snapped.tolist()) is None:
            hint = "; without --no-snap its products of inertia would be snapped to 0"
        self.fail(key, f"is not positive semi-definite (smallest eigenvalue {lowest:.6g}){hint}")

    # -- geometry ---------------------------------------------------------------------------

    def origin(self, matrix, key: str):
        """(xyz, [roll, pitch, yaw] as _Angle) of a yourdfpy 4x4 origin."""
        matrix = np.eye(4) if matrix is None else np.asarray(matrix, float)
        if not np.all(np.isfinite(matrix)):
            self.fail(key, "xyz and rpy must be finite numbers")
        xyz = [self.length(v, f"{key}.xyz[{i}]") for i, v in enumerate(matrix[:3, 3])]
        rpy = self.rotation(matrix[:3, :3], f"{key}.rpy")
        return np.array(xyz), rpy

    def rotation(self, R, key) -> list[_Angle]:
        """The rpy of a rotation matrix (yourdfpy keeps the matrix, not the text), snapped only
        if the snapped rotation stays within the angle tolerance of R."""
        angles = _rpy(R)
        before = len(self.snapped)
        rpy = [self.angle(v, f"{key}[{i}]") for i, v in enumerate(angles)]
        if np.max(np.abs(_rotation(rpy) - R)) > 2 * self.angle_tolerance:
            del self.snapped[before:]
            rpy = [_Angle(v) if v != 0 else _Angle(0.0, 0) for v in angles]
        return rpy


def _snapped_products(tensor: np.ndarray, key: str, mass: float) -> tuple[np.ndarray, list]:
    """``(tensor with its products of inertia within the tolerance of 0 set to 0, the notes of
    each)``. The tolerance: ``INERTIA_TOLERANCE`` of the trace, and at least the inertia of the
    link's mass at ``LENGTH_TOLERANCE`` (a link whose diagonal is 0: icub's head, ``ixz`` 2.4e-35
    and nothing else)."""
    tolerance = max(INERTIA_TOLERANCE * float(np.trace(tensor)), mass * LENGTH_TOLERANCE**2)
    snapped, notes = tensor.copy(), []
    for i, j, name in ((0, 1, "ixy"), (0, 2, "ixz"), (1, 2, "iyz")):
        v = tensor[i, j]
        if v != 0 and abs(v) <= tolerance:
            notes.append(f"{key}.{name}: {float(v)!r} -> 0")
            snapped[i, j] = snapped[j, i] = 0.0
    return snapped, notes


def _rpy(R) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw of ``R = Rz(y) Ry(p) Rx(r)``."""
    if abs(R[2, 0]) < 1.0 - 1e-12:
        return (
            math.atan2(R[2, 1], R[2, 2]),
            math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2])),
            math.atan2(R[1, 0], R[0, 0]),
        )
    if R[2, 0] < 0:  # pitch = pi/2
        return math.atan2(R[0, 1], R[1, 1]), math.pi / 2, 0.0
    return math.atan2(-R[0, 1], R[1, 1]), -math.pi / 2, 0.0


def _rotation(rpy: list[_Angle]) -> np.ndarray:
    (cr, sr), (cp, sp), (cy, sy) = (a.cos_sin() for a in rpy)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return _matmul(_matmul(Rz, Ry), Rx)


def _exact_rpy(R: np.ndarray) -> list[_Angle] | None:
    """The rpy of a signed permutation matrix as multiples of pi/2 (None if R is not one)."""
    if not np.all(np.isin(R, (-1.0, 0.0, 1.0))):
        return None
    angles = [_Angle(v, round(v / (math.pi / 2))) for v in _rpy(R)]
    if not np.array_equal(_rotation(angles), R):
        return None
    return [_Angle(0.0, 0) if a.quarter == 0 else a for a in angles]


@dataclass
class _Frame:
    """A link's pose in its body's frame: rotation, translation, and whether it is exactly the
    composition of one URDF origin (so the URDF's own rpy can be written unchanged)."""

    R: np.ndarray
    p: np.ndarray


def import_urdf(
    path,
    base: str,
    tip: str,
    name: str | None = None,
    snap: bool = True,
    angle_tolerance: float = ANGLE_TOLERANCE,
) -> ImportResult:
    """Read ``path`` and return the description text; raise :class:`UrdfError` on bad input.
    ``angle_tolerance``: how far (rad) from a multiple of pi/2 an angle is snapped to it.

    The text depends only on the file's content and name and on the options (deterministic), so
    a committed description can be checked by importing again.
    """
    import yourdfpy

    path = Path(path)
    command = f"amgen import-urdf {path.name} --base {base} --tip {tip}"
    command += (f" --name {name}" if name else "") + ("" if snap else " --no-snap")
    imp = _Importer(path, snap, angle_tolerance)
    if not (math.isfinite(angle_tolerance) and 0 < angle_tolerance < math.pi / 4):
        imp.fail("--angle-tolerance", f"must be in (0, pi/4) rad, got {angle_tolerance}")
    if angle_tolerance != ANGLE_TOLERANCE:
        command += f" --angle-tolerance {angle_tolerance!r}"
    if not path.is_file():
        imp.fail("", "no such URDF file")
    logger = logging.getLogger("yourdfpy")
    records = _Records()
    logger.addHandler(records)
    propagate, logger.propagate = logger.propagate, False
    try:
        with warnings.catch_warnings():
            # the parser's sin(inf) of an rpy: its origin is refused below, as not finite
            warnings.simplefilter("ignore", RuntimeWarning)
            robot = yourdfpy.URDF.load(
                str(path),
                build_scene_graph=False,
                load_meshes=False,
                build_collision_scene_graph=False,
                load_collision_meshes=False,
            )
    except Exception as exc:  # noqa: BLE001 - the parser's own message, whatever its type
        raise UrdfError(path, "", f"cannot read URDF: {exc}") from None
    finally:
        logger.removeHandler(records)
        logger.propagate = propagate
    if records.errors:  # yourdfpy falls back to a recovering parser on malformed XML: refuse
        imp.fail("", f"not valid URDF XML: {records.errors[0]}")
    if robot.robot is None or not robot.robot.links:
        imp.fail("", "no links in the URDF")
    links = {link.name: link for link in robot.robot.links}
    joints = list(robot.robot.joints)
    parent_joint: dict[str, object] = {}
    for j in joints:
        for end, link_name in (("parent", j.parent), ("child", j.child)):
            if link_name not in links:
                imp.fail(f"joints.{j.name}.{end}", f"no link {link_name!r} in the URDF")
        if j.child in parent_joint:
            imp.fail(
                f"joints.{j.name}",
                f"closed chain: link {j.child!r} is the child of two "
                f"joints ({parent_joint[j.child].name!r}, {j.name!r})",
            )
        parent_joint[j.child] = j
    for link_name, key in ((base, "--base"), (tip, "--tip")):
        if link_name not in links:
            imp.fail(key, f"no link {link_name!r} in the URDF (links: {', '.join(sorted(links))})")
    roots = [n for n in links if n not in parent_joint]
    if not roots:
        imp.fail("joints", "closed chain: every link has a parent joint")
    # the path from the base to the tip
    path_joints, link_name, seen = [], tip, set()
    while link_name != base:
        if link_name in seen:
            imp.fail("joints", f"closed chain through link {link_name!r}")
        seen.add(link_name)
        if link_name not in parent_joint:
            imp.fail("--tip", f"link {tip!r} is not below the base link {base!r}")
        j = parent_joint[link_name]
        path_joints.append(j)
        link_name = j.parent
    path_joints.reverse()
    for j in path_joints:
        if j.type not in MOVABLE + ("fixed",):
            imp.fail(
                f"joints.{j.name}.type",
                f"{j.type} joints are not supported (only revolute, "
                "continuous and fixed joints between base and tip)",
            )
    movable = [j for j in path_joints if j.type in MOVABLE]
    if not movable:
        imp.fail("--tip", f"no revolute or continuous joint between {base!r} and {tip!r}")
    on_path = {j.name for j in path_joints}

    # Every link in a body: group 0 = platform, i = the child of arm joint i; its pose there.
    children: dict[str, list] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    group = {base: 0}
    pose = {base: _Frame(np.eye(3), np.zeros(3))}
    order, dropped = [base], []
    # joint frames (before the axis rotation) in the body frame of their parent link
    joint_frames: dict[str, tuple[int, np.ndarray, np.ndarray, list[_Angle] | None]] = {}
    stack = [base] + _rigid_ancestors(base, parent_joint, pose, imp)
    for link_name in stack[1:]:
        group[link_name] = 0
        order.append(link_name)
    while stack:
        parent = stack.pop()
        for j in sorted(children.get(parent, []), key=lambda j: j.name):
            if j.child in pose:  # the way up from the base to a rigid ancestor
                continue
            key = f"joints.{j.name}.origin"
            xyz, rpy = imp.origin(j.origin, key)
            R = _matmul(pose[parent].R, _rotation(rpy))
            p = pose[parent].p + _matmul(pose[parent].R, xyz)
            if j.type == "fixed":
                group[j.child] = group[parent]
                pose[j.child] = _Frame(R, p)
            elif j.name in on_path:
                single = rpy if np.array_equal(pose[parent].R, np.eye(3)) else None
                joint_frames[j.name] = (group[parent], R, p, single)
                group[j.child] = movable.index(j) + 1
                pose[j.child] = _Frame(np.eye(3), np.zeros(3))
            else:
                dropped.extend(_subtree(j.child, children))
                continue
            order.append(j.child)
            stack.append(j.child)
    above = sorted(set(links) - set(order) - set(dropped))
    if dropped or above:
        imp.warnings.append(
            "links off the base-to-tip path dropped: " + ", ".join(sorted(dropped) + above)
        )

    bodies = [_Body() for _ in range(len(movable) + 1)]
    for link_name in order:
        link = links[link_name]
        inertial = link.inertial
        if inertial is None or inertial.mass is None:
            bodies[group[link_name]].links.append(link_name)
            continue
        key = f"links.{link_name}.inertial"
        mass = float(inertial.mass)
        if not math.isfinite(mass) or mass < 0:
            imp.fail(f"{key}.mass", f"must be finite and >= 0, got {mass}")
        xyz, rpy = imp.origin(inertial.origin, f"{key}.origin")
        tensor = imp.inertia(
            np.zeros((3, 3)) if inertial.inertia is None else inertial.inertia,
            f"{key}.inertia",
            mass,
        )
        frame = pose[link_name]
        R = _matmul(frame.R, _rotation(rpy))
        rotated = _matmul(_matmul(R, tensor), R.T)
        bodies[group[link_name]].add(mass, frame.p + _matmul(frame.R, xyz), rotated, link_name)
    for i, body in enumerate(bodies):
        if body.mass <= 0:
            what = "the platform" if i == 0 else f"arm link {i} ({movable[i - 1].name})"
            imp.fail(
                f"links.{body.links[0]}.inertial",
                f"{what} has no mass (links {', '.join(body.links)})",
            )
    tip_frame = pose[tip]
    ee_group = group[tip]
    if ee_group != len(movable):
        imp.fail("--tip", "the tip must be below the last arm joint")

    return ImportResult(
        _render(
            imp, path, robot, base, tip, name, movable, joint_frames, bodies, tip_frame, command
        ),
        imp.snapped,
        imp.warnings,
        sorted(set(links) - set(order)),
    )


def _rigid_ancestors(base: str, parent_joint, pose, imp) -> list[str]:
    """The links above ``base`` up to its first movable ancestor joint (or the root), fixed to it
    and so part of the platform; their poses in the base frame go into ``pose``."""
    out, link = [], base
    while link in parent_joint and parent_joint[link].type == "fixed":
        j = parent_joint[link]
        xyz, rpy = imp.origin(j.origin, f"joints.{j.name}.origin")
        R = _matmul(pose[link].R, _rotation(rpy).T)  # the inverse of the joint's transform
        pose[j.parent] = _Frame(R, pose[link].p - _matmul(R, xyz))
        link = j.parent
        out.append(link)
    return out


class _Records(logging.Handler):
    """The parser's error messages, kept instead of printed."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.errors: list[str] = []

    def emit(self, record):
        self.errors.append(record.getMessage())


def _subtree(link: str, children) -> list[str]:
    out, stack = [], [link]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(j.child for j in children.get(n, []))
    return out


# --------------------------------------------------------------------------------------------
# The description text


def _render(imp, path, robot, base, tip, name, movable, joint_frames, bodies, tip_frame, command):
    given = name
    name = name or re.sub(r"[^a-z0-9_]", "_", (robot.robot.name or path.stem).lower())
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        origin = "robot name" if robot.robot.name else "file name"
        source = "" if given else f" (from the URDF's {origin})"
        imp.fail(
            "--name",
            f"{name!r}{source} is not usable as a robot name (a lower case letter, then lower "
            "case letters, digits, _)" + ("" if given else ": give one with --name"),
        )
    params: list[tuple[str, float, str, str]] = []

    def param(pname, value, unit, doc):
        params.append((pname, value, unit, doc))
        return f'"{pname}"'

    def vector(prefix, values, unit, doc):
        out = []
        for axis, v in zip("xyz", values):
            v = imp.length(v, f"{doc} {axis}") if imp.snap else float(v)
            out.append("0" if v == 0 else param(f"{prefix}_{axis}", v, unit, f"{doc}, {axis}"))
        return "[" + ", ".join(out) + "]"

    def body_table(suffix, body, where):
        tensor = body.inertia
        if len(body.links) > 1:
            tensor = imp.inertia(tensor, f"{where} (merged)", body.mass)
        mass = param(f"m{suffix}", body.mass, "kg", f"{where}: mass")
        com = vector(f"c{suffix}", body.com, "m", f"{where}: centre of mass")
        entries = []
        for (i, j), e in zip(
            ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)), ("xx", "yy", "zz", "xy", "xz", "yz")
        ):
            v = float(tensor[i, j]) + 0.0
            entries.append(
                "0"
                if v == 0
                else param(f"I{suffix}_{e}", v, "kg m^2", f"{where}: inertia I{e} about the CoM")
            )
        return f"{{ mass = {mass}, com = {com}, inertia = [{', '.join(entries)}] }}"

    links_doc = [", ".join(b.links) for b in bodies]
    base_body = body_table("_u", bodies[0], "platform")
    joint_blocks = []
    offsets = []
    for j in movable:
        _, R, p, single = joint_frames[j.name]
        rpy = single if single is not None else (_exact_rpy(R) if imp.snap else None)
        if rpy is None:
            rpy = imp.rotation(R, f"joints.{j.name} (composed with fixed joints) rpy")
        offsets.append((p, rpy))
    mount = vector("d0", offsets[0][0], "m", "mount: first joint in the platform frame")
    for i, j in enumerate(movable, start=1):
        axis = imp.axis(j.axis if j.axis is not None else (1.0, 0.0, 0.0), f"joints.{j.name}.axis")
        rpy = offsets[i - 1][1]
        block = [
            f"[[arm.joint]]  # URDF joint {j.name} ({j.type}), link {links_doc[i]}",
            f'name = "q{i}"',
            "axis = [" + ", ".join(_axis_number(a) for a in axis) + "]",
        ]
        if any(a.value != 0 or a.quarter not in (0, None) for a in rpy):
            block.append("rpy = [" + ", ".join(a.text() for a in rpy) + "]")
        if i < len(movable):
            block.append(
                "next = "
                + vector(f"d{i}", offsets[i][0], "m", f"joint {i + 1} in the frame of link {i}")
            )
        block.append(f"body = {body_table(str(i), bodies[i], f'link {i}')}")
        joint_blocks.append(block)
    ee = vector("e", tip_frame.p, "m", f"end-effector (link {tip}) in the frame of the last link")
    params.append(("g0", 9.81, "m/s^2", "gravity"))

    n = 4 + len(movable)
    gp = list(_GP) + [_GP_JOINT] * len(movable)
    gd = list(_GD) + [_GD_JOINT] * len(movable)
    orientation = _orientation(movable, joint_frames, imp)

    out = [
        f"# Imported from {path.name} by `{command}`.",
        "# Re-import instead of editing (tests/test_urdf.py checks it is reproduced byte for",
        "# byte). Numbers are parameters with the URDF's values as defaults; exact zeros and",
        "# rotations are structure.",
        "[robot]",
        f'name = "{name}"',
        f'summary = "imported from {path.name} (base {base}, tip {tip})"',
        "",
        "[parameters]",
    ]
    for pname, value, unit, doc in params:
        out.append(f'{pname} = {{ value = {_number(value)}, unit = "{unit}", doc = "{doc}" }}')
    for gain, values in (("Gp", gp), ("Gb", gp), ("Gd", gd)):
        out.append(f"{gain} = {{ value = [{', '.join(_number(v) for v in values)}] }}")
    out += [
        "",
        "[base]  # links " + links_doc[0],
        'gravity = "g0"',
        f"body = {base_body}",
        "",
        "[arm]",
        f"mount = {mount}",
    ]
    for block in joint_blocks:
        out += [""] + block
    out += [
        "",
        "[end_effector]",
        f"offset = {ee}",
        "orientation = { " + ", ".join(f"{c} = {v}" for c, v in orientation) + " }",
    ]
    assert n == len(gp)
    return "\n".join(out) + "\n"


def _orientation(movable, joint_frames, imp):
    """psi, plus the leading joints whose axis is the platform's z axis (they turn the heading)."""
    out = [("psi", 1)]
    for i, j in enumerate(movable, start=1):
        _, R, _, _ = joint_frames[j.name]
        a = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), float)
        world = _matmul(R, a / np.linalg.norm(a))
        if not np.allclose(np.abs(world), (0, 0, 1), atol=1e-12):
            break
        out.append((f"q{i}", int(round(world[2]))))
    return out


def write_description(text: str, out) -> None:
    """Write the description after checking that it loads (atomic: a temporary file renamed)."""
    import os
    import tempfile

    from amgen.model.description import load_description

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".toml", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        load_description(tmp)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
