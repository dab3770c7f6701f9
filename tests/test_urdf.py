"""URDF import (``amgen import-urdf``) and the imported robots checked against Pinocchio.

Pinocchio (``pin`` on PyPI, a test dependency) is the independent source: its own URDF parser,
its own merging of fixed joints and its own rigid-body algorithms (CRBA for Mbar, RNEA for the
Coriolis and gravity terms). The platform's motion is its root joint, a composite of
translations along x, y, z and a rotation about z (the yaw-only platform of Remark 1), so its
configuration and velocity vectors are amgen's ``q`` and ``q_dot``.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from amgen import resources
from amgen.errors import FileError
from amgen.model.description import load_description
from amgen.model.urdf import ANGLE_TOLERANCE, import_urdf
from amgen.runtime import loader
from tests import pinocchio_reference as reference
from tests.conftest import require

URDF = resources.robots() / "urdf"
# bundled robot -> (URDF file, base link, tip link): what `amgen import-urdf` was run with
IMPORTED = {
    "borinot": ("borinot_flying_arm_2.urdf", "borinot__base_link", "flying_arm_2__ee"),
    "hextilt": ("hextilt_flying_arm_5.urdf", "hextilt__base_link", "flying_arm_5__gripper"),
}


def _pinocchio():
    require(importlib.util.find_spec("pinocchio") is not None, "Pinocchio (pip install pin)")
    import pinocchio as pin

    return pin


# --------------------------------------------------------------------------------------------
# The importer


@pytest.mark.parametrize("name", sorted(IMPORTED))
def test_import_reproduces_the_bundled_description(name):
    urdf, base, tip = IMPORTED[name]
    result = import_urdf(URDF / urdf, base, tip, name=name)
    committed = (resources.robots() / f"{name}.toml").read_text(encoding="utf-8")
    assert result.text == committed


def test_cli_writes_the_description_and_reports_snapping(tmp_path):
    urdf, base, tip = IMPORTED["borinot"]
    out = tmp_path / "b.toml"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "amgen.cli",
            "import-urdf",
            str(URDF / urdf),
            "--base",
            base,
            "--tip",
            tip,
            "--name",
            "borinot",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert out.read_text() == (resources.robots() / "borinot.toml").read_text()
    # 1.5708 in the URDF is pi/2 in the description, and the report says so
    assert "flying_arm_2__j_bl_link1.origin.rpy[0]: 1.5708 -> pi/2" in run.stderr


def test_snapping_removes_the_rounding_terms():
    urdf, base, tip = IMPORTED["borinot"]
    snapped = import_urdf(URDF / urdf, base, tip, name="b")
    raw = import_urdf(URDF / urdf, base, tip, name="b", snap=False)
    assert snapped.snapped and not raw.snapped
    assert 'rpy = ["pi/2", 0, "pi"]' in snapped.text
    assert "rpy = [1.5708" in raw.text


def _write(tmp_path, body: str) -> Path:
    link = (
        '<link name="{0}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0"'
        ' ixz="0" iyz="0"/></inertial></link>'
    )
    links = "".join(link.format(n) for n in ("base", "a", "b", "c"))
    path = tmp_path / "r.urdf"
    path.write_text(f'<?xml version="1.0"?><robot name="r">{links}{body}</robot>')
    return path


def _joint(name, kind, parent, child):
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )


def test_prismatic_joint_on_the_path_is_an_error(tmp_path):
    path = _write(
        tmp_path,
        _joint("j1", "revolute", "base", "a")
        + _joint("j2", "prismatic", "a", "b")
        + _joint("j3", "fixed", "base", "c"),
    )
    with pytest.raises(FileError, match=r"joints\.j2\.type: prismatic joints are not supported"):
        import_urdf(path, "base", "b")


def test_a_urdf_name_that_is_no_robot_name_asks_for_one(tmp_path):
    """double_pendulum.urdf of example-robot-data is ``<robot name="2dof_planar">``."""
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a"))
    path.write_text(path.read_text().replace('<robot name="r">', '<robot name="2dof_planar">'))
    with pytest.raises(
        FileError,
        match=r"--name: '2dof_planar' \(from the URDF's robot name\).*: give one with --name",
    ):
        import_urdf(path, "base", "a")
    assert import_urdf(path, "base", "a", name="planar").text.count('name = "planar"') == 1


def test_branch_is_dropped_with_a_warning(tmp_path):
    path = _write(
        tmp_path,
        _joint("j1", "revolute", "base", "a")
        + _joint("j2", "revolute", "a", "b")
        + _joint("j3", "revolute", "a", "c"),
    )
    result = import_urdf(path, "base", "b")
    assert result.warnings == ["links off the base-to-tip path dropped: c"]
    assert result.dropped == ["c"]


def _platform(text: str) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia tensor (about it) of a description's platform."""
    values = {k: v["value"] for k, v in tomllib.loads(text)["parameters"].items()}
    com = [values.get(f"c_u_{a}", 0.0) for a in "xyz"]
    xx, yy, zz, xy, xz, yz = (
        values.get(f"I_u_{e}", 0.0) for e in ("xx", "yy", "zz", "xy", "xz", "yz")
    )
    tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return values["m_u"], np.array(com), tensor


def test_a_base_below_the_root_carries_its_rigid_ancestors(tmp_path):
    """--base need not be the URDF's root (an arm on a larger robot): the links fixed above it are
    part of the platform, in the base frame; a movable joint above ends it (dropped, warned).
    Expected by hand: ``top`` (mass 2, inertia diag(1, 2, 3) g m^2 about its origin) sits, in
    the base frame, at -Rz(pi/2)^T (0.1, 0.2, 0.3) = (-0.2, 0.1, -0.3), its x axis along the
    base's -y: the tensor there is diag(2, 1, 3) g m^2; ``base`` (mass 1) is at the origin."""
    inertial = (
        '<inertial><mass value="{0}"/><inertia ixx="{1}" iyy="{2}" izz="{3}" ixy="0" ixz="0"'
        ' iyz="0"/></inertial>'
    )
    links = {
        "ground": inertial.format(5, 1, 1, 1),
        "top": inertial.format(2, 1e-3, 2e-3, 3e-3),
        "base": inertial.format(1, 0, 0, 0),
        "a": inertial.format(1, 1, 1, 1),
    }
    path = tmp_path / "r.urdf"
    path.write_text(
        '<?xml version="1.0"?><robot name="r">'
        + "".join(f'<link name="{n}">{i}</link>' for n, i in links.items())
        + _joint("lift", "revolute", "ground", "top")
        + '<joint name="mount" type="fixed"><parent link="top"/><child link="base"/>'
        '<origin xyz="0.1 0.2 0.3" rpy="0 0 1.5707963267948966"/></joint>'
        + _joint("j1", "revolute", "base", "a")
        + "</robot>"
    )
    result = import_urdf(path, "base", "a")
    assert result.warnings == ["links off the base-to-tip path dropped: ground"]
    assert result.dropped == ["ground"]
    assert "[base]  # links base, top\n" in result.text
    mass, com, tensor = _platform(result.text)
    top = np.array([-0.2, 0.1, -0.3])
    assert mass == 3
    np.testing.assert_allclose(com, 2 / 3 * top, rtol=1e-15, atol=1e-16)
    arms = [(2.0, top - com), (1.0, -com)]  # parallel axes: m (|r|^2 E - r r^T) about the CoM
    expected = np.diag([2e-3, 1e-3, 3e-3]) + sum(
        m * (r @ r * np.eye(3) - np.outer(r, r)) for m, r in arms
    )
    np.testing.assert_allclose(tensor, expected, rtol=1e-14, atol=1e-18)


def test_the_platform_from_a_link_below_the_root_is_the_same_body(tmp_path):
    """hextilt imported with the arm's own base link (fixed below the root) as --base: the same
    platform, moved into that link's frame by the placement Pinocchio's parser gives it, and
    the same arm; the mount offset moves with it (tolerance: the importer's sums are exactly
    rounded, so the two imports differ by a few ulps of the transformed values)."""
    pin = _pinocchio()
    urdf, base, tip = IMPORTED["hextilt"]
    rebased = import_urdf(URDF / urdf, "flying_arm_5__base_link", tip, name="hextilt")
    assert rebased.warnings == []
    committed = (resources.robots() / "hextilt.toml").read_text(encoding="utf-8")
    model = pin.buildModelFromUrdf(str(URDF / urdf))
    frame = model.frames[model.getFrameId("flying_arm_5__base_link")]
    assert frame.parentJoint == 0 and base == "hextilt__base_link"  # the root: the universe
    R, p = frame.placement.rotation, frame.placement.translation
    mass, com, tensor = _platform(committed)
    new_mass, new_com, new_tensor = _platform(rebased.text)
    assert new_mass == pytest.approx(mass, rel=1e-15)
    np.testing.assert_allclose(new_com, R.T @ (com - p), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(new_tensor, R.T @ tensor @ R, rtol=1e-13, atol=1e-18)

    old, new = tomllib.loads(committed), tomllib.loads(rebased.text)
    assert new["arm"]["joint"] == old["arm"]["joint"]
    np.testing.assert_allclose(_mount(new), R.T @ (_mount(old) - p), rtol=1e-15, atol=1e-17)


def _mount(description: dict) -> np.ndarray:
    values = description["parameters"]
    return np.array([values[v]["value"] if v else 0.0 for v in description["arm"]["mount"]])


@pytest.mark.parametrize("end", ["parent", "child"])
def test_a_joint_to_a_link_that_is_not_there_is_an_error(tmp_path, end):
    """yourdfpy reads such a file; URDF (and Pinocchio's parser) refuse it."""
    ends = {"parent": ("nowhere", "c"), "child": ("a", "nowhere")}[end]
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a") + _joint("j2", "fixed", *ends))
    with pytest.raises(FileError, match=rf"joints\.j2\.{end}: no link 'nowhere' in the URDF"):
        import_urdf(path, "base", "a")


@pytest.mark.parametrize(
    "old,new,message",
    [
        (
            '<axis xyz="0 1 0"/>',
            '<axis xyz="0 1 0"/><origin xyz="nan 0 0"/>',
            r"joints\.j1\.origin: ",
        ),
        (
            '<axis xyz="0 1 0"/>',
            '<axis xyz="0 1 0"/><origin rpy="0 inf 0"/>',
            r"joints\.j1\.origin: ",
        ),
        (
            '<axis xyz="0 1 0"/>',
            '<axis xyz="-1"/>',
            r"joints\.j1\.axis: not a usable rotation axis",
        ),
        ('ixx="1" iyy="1" izz="1" ixy="0"', 'ixx="1" iyy="1" izz="1" ixy="2"', "semi-definite"),
        ('ixx="1" iyy="1"', 'ixx="nan" iyy="1"', "must be six finite numbers"),
    ],
)
def test_unusable_numbers_are_errors_that_name_them(tmp_path, old, new, message):
    """Found by the property test of tests/test_properties.py: each passed the importer and
    made a description that did not load (or a ValueError)."""
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a"))
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(FileError, match=message):
        import_urdf(path, "base", "a")


def _with_inertia(tmp_path, link: str, tensor) -> Path:
    """The two-link robot of :func:`_write` with ``link``'s tensor ``[[xx, xy, xz], ...]``."""
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a"))
    (xx, xy, xz), (_, yy, yz), (_, _, zz) = tensor
    old = f'<link name="{link}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0"'
    new = f'<link name="{link}"><inertial><mass value="1"/><inertia ixx="{xx!r}" iyy="{yy!r}" '
    new += f'izz="{zz!r}" ixy="{xy!r}"'
    text = path.read_text().replace(old, new, 1)
    text = text.replace(f'{new} ixz="0" iyz="0"', f'{new} ixz="{xz!r}" iyz="{yz!r}"', 1)
    assert f'ixz="{xz!r}"' in text or xz == 0
    path.write_text(text)
    return path


def test_a_zero_tensor_with_a_rounding_product_is_snapped_not_refused(tmp_path):
    """icub_reduced.urdf's head: ixx = iyy = izz = 0, ixz = 2.40741e-35. Relative to its trace
    (0) no product was small, and the tensor, indefinite by 2.4e-35, was refused; a product
    below the link's mass times LENGTH_TOLERANCE^2 (1e-12 kg m^2 here) is now snapped."""
    tiny = [[0.0, 0.0, 2.40741e-35], [0.0, 0.0, 0.0], [2.40741e-35, 0.0, 0.0]]
    path = _with_inertia(tmp_path, "a", tiny)
    result = import_urdf(path, "base", "a")
    assert any(
        n.startswith("links.a.inertial.inertia.ixz: 2.40741e-35 -> 0") for n in result.snapped
    )
    joint = tomllib.loads(result.text)["arm"]["joint"][0]
    assert joint["body"]["inertia"][3:] == [0, 0, 0]
    with pytest.raises(
        FileError,
        match=r"links\.a\.inertial\.inertia: is not positive "
        r"semi-definite .*without --no-snap its products of inertia would be",
    ):
        import_urdf(path, "base", "a", snap=False)
    large = [[0.0, 0.0, 1e-11], [0.0, 0.0, 0.0], [1e-11, 0.0, 0.0]]  # above the floor: refused
    with pytest.raises(FileError, match="is not positive semi-definite"):
        import_urdf(_with_inertia(tmp_path, "a", large), "base", "a")


def test_a_product_is_not_snapped_where_that_makes_the_tensor_indefinite(tmp_path):
    """A singular tensor (rank 2) whose ixy, 3.9e-9, is within 1e-6 of the trace: set to 0,
    the smallest eigenvalue would be -5.3e-10, and the description written would not load.
    The tensor is kept as it is."""
    singular = [
        [0.033259783401407124, 3.8838212871339595e-09, -0.11511829401613416],
        [3.8838212871339595e-09, 0.2875332318394924, -0.07439159144589659],
        [-0.11511829401613416, -0.07439159144589659, 0.41769266107781083],
    ]
    result = import_urdf(_with_inertia(tmp_path, "a", singular), "base", "a")
    assert not [n for n in result.snapped if "inertia" in n]
    description = tmp_path / "a.toml"
    description.write_text(result.text)
    load_description(description)  # a possible inertia: it loads


def test_snapped_axis_components_are_reported_as_numbers(tmp_path):
    """icub's axes (``6.12323e-17``) were reported as ``np.float64(6.12323e-17) -> 0``."""
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a"))
    path.write_text(
        path.read_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="6.12323e-17 1 0"/>')
    )
    assert import_urdf(path, "base", "a").snapped == ["joints.j1.axis[0]: 6.12323e-17 -> 0"]


def test_an_angle_near_a_right_angle_is_named_and_a_wider_tolerance_snaps_it(tmp_path):
    """tiago_pro.urdf writes pi as 3.14 (1.6e-3 rad off): not snapped, every term after it is
    a sum, and its derivation grew past 12 GB. The import names it and the tolerance to use."""
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a"))
    path.write_text(
        path.read_text().replace(
            '<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><origin rpy="0 0 3.14"/>'
        )
    )
    kept = import_urdf(path, "base", "a", name="r")
    warning, dropped = kept.warnings
    assert dropped == "links off the base-to-tip path dropped: b, c"
    assert warning.startswith("joints.j1.origin.rpy[2]: 3.14 is 0.0016 rad from pi, beyond the")
    assert warning.endswith("If it means pi, import with --angle-tolerance 0.0032")
    assert "rpy = [0, 0, 3.14]" in kept.text
    wider = import_urdf(path, "base", "a", name="r", angle_tolerance=0.0032)
    assert wider.warnings == [dropped] and wider.snapped == ["joints.j1.origin.rpy[2]: 3.14 -> pi"]
    assert 'rpy = [0, 0, "pi"]' in wider.text
    assert "--angle-tolerance 0.0032`" in wider.text.splitlines()[0]  # the command to re-import
    assert import_urdf(path, "base", "a", name="r", snap=False).warnings == [dropped]
    for bad in (0.0, -1.0, float("nan"), 1.0):
        with pytest.raises(FileError, match=r"--angle-tolerance: must be in \(0, pi/4\) rad"):
            import_urdf(path, "base", "a", name="r", angle_tolerance=bad)


def test_the_cli_takes_the_angle_tolerance(tmp_path):
    path = _write(tmp_path, _joint("j1", "revolute", "base", "a"))
    path.write_text(
        path.read_text().replace(
            '<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><origin rpy="0 0 3.14"/>'
        )
    )
    command = [sys.executable, "-m", "amgen.cli", "import-urdf", str(path), "--base", "base"]
    command += ["--tip", "a", "--name", "r", "--angle-tolerance", "0.0032"]
    run = subprocess.run(command, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert 'rpy = [0, 0, "pi"]' in run.stdout
    assert "amgen: snapped: joints.j1.origin.rpy[2]: 3.14 -> pi" in run.stderr
    run = subprocess.run(command[:-1] + ["x"], capture_output=True, text=True)
    assert run.returncode == 2 and "--angle-tolerance" in run.stderr
    usage = subprocess.run(command[:4] + ["--help"], capture_output=True, text=True).stdout
    assert f"(default {ANGLE_TOLERANCE:g}, urdf.ANGLE_TOLERANCE)" in " ".join(usage.split())


def test_closed_chain_is_an_error(tmp_path):
    path = _write(
        tmp_path,
        _joint("j1", "revolute", "base", "a")
        + _joint("j2", "revolute", "a", "b")
        + _joint("j3", "revolute", "base", "b")
        + _joint("j4", "fixed", "base", "c"),
    )
    with pytest.raises(FileError, match="closed chain"):
        import_urdf(path, "base", "b")


def test_bad_urdf_exits_2_and_writes_nothing(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='x'><link name='a'/>")
    out = tmp_path / "out.toml"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "amgen.cli",
            "import-urdf",
            str(path),
            "--base",
            "a",
            "--tip",
            "a",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.startswith(f"amgen: error: {path}: ")
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# Against Pinocchio


@pytest.mark.parametrize("name", sorted(IMPORTED))
def test_matches_pinocchio_at_random_states_and_parameters(name):
    """1000 states (10 parameter sets x 100 states), every parameter scaled by U(0.5, 1.5).

    Both sides are double-precision evaluations of the same rigid-body model; entries are sums
    of a few hundred products of O(1) numbers, so they agree to ~1e-14; 1e-10 leaves room for
    the conditioning of the smallest entries (relative to each matrix's largest entry)."""
    pin = _pinocchio()
    desc = load_description(name)
    mod = loader.python_module(desc)
    rng = np.random.default_rng(12)
    worst = dict.fromkeys(reference.QUANTITIES, 0.0)
    for _ in range(10):
        values = {
            k: (v if isinstance(v, list) else v * rng.uniform(0.5, 1.5))
            for k, v in desc.defaults().items()
        }
        model = reference.platform_model(pin, URDF / IMPORTED[name][0])
        model = reference.set_parameters(pin, model, desc, values)
        assert model.nq == desc.n and model.nv == desc.n
        for key, err in reference.compare(pin, model, desc, mod, values, rng, 100).items():
            worst[key] = max(worst[key], err)
    print(name, worst)
    assert max(worst.values()) <= 1e-10, worst


@pytest.mark.parametrize("name", sorted(IMPORTED))
def test_defaults_match_the_urdf_in_pinocchio(name):
    """The description at its defaults against Pinocchio's model of the unmodified URDF, to the
    snapping tolerance (``reference.DEFAULTS_LIMIT``; joint rotations within twice the angle
    tolerance: a snapped angle moves by less than ``ANGLE_TOLERANCE``)."""
    pin = _pinocchio()
    desc = load_description(name)
    urdf, _, tip = IMPORTED[name]
    worst = reference.defaults_difference(pin, desc, loader.python_module(desc), URDF / urdf, tip)
    print(name, worst)
    assert worst.pop("rpy") <= 2 * ANGLE_TOLERANCE
    assert max(worst.values()) <= reference.DEFAULTS_LIMIT, worst


def test_pinocchio_reference_leaves_out_the_dropped_links(tmp_path):
    """The reference of an import that dropped a branch has no joint or mass of it: borinot
    with a heavy branch added below its first arm link (a revolute joint, so the import drops
    it) imports as the bundled borinot and matches Pinocchio's model of that URDF less the
    branch to the snapping tolerance; with the branch (its 5 kg and its joint) kept in, the
    reference refuses the comparison (a joint more than the description)."""
    pin = _pinocchio()
    urdf, base, tip = IMPORTED["borinot"]
    branch = (
        '<link name="extra"><inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" '
        'ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="to_extra" type="revolute">'
        '<parent link="flying_arm_2__link1"/><child link="extra"/><origin xyz="0.1 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    path = tmp_path / urdf
    path.write_text((URDF / urdf).read_text().replace("</robot>", branch + "</robot>"))
    result = import_urdf(path, base, tip, name="borinot")
    assert result.warnings == ["links off the base-to-tip path dropped: extra"]
    assert result.dropped == ["extra"]
    assert result.text == (resources.robots() / "borinot.toml").read_text()
    desc = load_description("borinot")
    mod = loader.python_module(desc)
    worst = reference.defaults_difference(pin, desc, mod, path, tip, frozenset(result.dropped))
    assert worst.pop("rpy") <= 2 * ANGLE_TOLERANCE
    assert max(worst.values()) <= reference.DEFAULTS_LIMIT, worst
    with pytest.raises(ValueError, match="nv = 7, the description n = 6"):
        reference.defaults_difference(pin, desc, mod, path, tip)


def test_pinocchio_reference_gives_a_continuous_joint_its_cos_sin_pair(tmp_path):
    """borinot with its first arm joint continuous (kinova's kind: no limits) imports as the
    bundled borinot; Pinocchio's model then has nq = nv + 1 (that joint's configuration is its
    (cos, sin) pair), and the reference still matches it to the snapping tolerance."""
    pin = _pinocchio()
    urdf, base, tip = IMPORTED["borinot"]
    text = (URDF / urdf).read_text()
    joint = '<joint name="flying_arm_2__j_bl_link1" type="revolute"'
    assert text.count(joint) == 1
    path = tmp_path / urdf
    path.write_text(text.replace(joint, joint.replace("revolute", "continuous")))
    result = import_urdf(path, base, tip, name="borinot")
    assert result.text == (resources.robots() / "borinot.toml").read_text().replace(
        "flying_arm_2__j_bl_link1 (revolute)", "flying_arm_2__j_bl_link1 (continuous)"
    )
    model = reference.platform_model(pin, path)
    assert (model.nq, model.nv) == (7, 6)
    desc = load_description("borinot")
    worst = reference.defaults_difference(pin, desc, loader.python_module(desc), path, tip)
    assert worst.pop("rpy") <= 2 * ANGLE_TOLERANCE
    assert max(worst.values()) <= reference.DEFAULTS_LIMIT, worst


def test_the_importers_products_do_not_depend_on_the_order_of_their_sums():
    """The numbers written into a description come from ``urdf._matmul``, whose entries are
    exactly rounded sums: the same bits whatever the order of the terms, as on any machine
    (BLAS's kernels, chosen per CPU, sum and fuse in their own orders; the bundled hextilt
    description once differed by an ulp between two hosts)."""
    from amgen.model.urdf import _matmul

    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.normal(size=(3, 3)) * 10.0 ** rng.integers(-8, 9, size=(3, 3))
        b = rng.normal(size=(3, 3)) * 10.0 ** rng.integers(-8, 9, size=(3, 3))
        v = rng.normal(size=3)
        for order in ([1, 2, 0], [2, 0, 1], [2, 1, 0]):
            assert np.array_equal(_matmul(a[:, order], b[order]), _matmul(a, b))
            assert np.array_equal(_matmul(a[:, order], v[order]), _matmul(a, v))
    assert _matmul([[1e16, 1.0, -1e16]], [1.0, 1.0, 1.0]) == [1.0]  # summed left to right: 0
