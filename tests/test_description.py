"""Robot descriptions: the bundled ones load; invalid ones stop with one clear message."""

import re
import subprocess
import sys

import pytest

from amgen import resources
from amgen.errors import DescriptionError
from amgen.model.description import load_description

PAPER = (resources.robots() / "paper.toml").read_text()


def test_paper_structure(paper):
    assert paper.coordinates == ("x", "y", "z", "psi", "q1", "q2", "q3")
    assert paper.velocities == ("v_f", "v_l", "v_e", "omega", "q1_dot", "q2_dot", "q3_dot")
    names = [p.name for p in paper.parameters]
    assert names == [
        "m_u",
        "I_u",
        "m1",
        "m2",
        "m3",
        "I1",
        "I2",
        "I3",
        "l1",
        "l2",
        "l3",
        "g0",
        "Gp",
        "Gb",
        "Gd",
    ]
    assert paper.orientation == (("psi", 1), ("q1", 1))


def _write(tmp_path, text, name="robot.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# (what to replace in paper.toml, with what, the key the message must name, a phrase it must
# contain)
BROKEN = [
    ('name = "paper"', 'name = "paper"\ncolour = "red"', "robot.colour", "unknown key"),
    ("m2 = { value = 0.30,", "m2 = { value = -0.30,", "parameters.m2", "must be > 0"),
    ("m2 = { value = 0.30,", 'm2 = { value = "heavy",', "parameters.m2.value", "must be a number"),
    (
        'axis = [0, -1, 0]\nnext = [0, 0, "-l2"]',
        'axis = [0, 0, 0]\nnext = [0, 0, "-l2"]',
        "arm.joint[1].axis",
        "zero vector",
    ),
    ('name = "q2"', 'name = "q1"', "arm.joint[1].name", "duplicate"),
    ('name = "q2"', 'name = "l2"', "arm.joint[1].name", "duplicate"),
    (
        'mount = [0, 0, "-l1"]',
        'mount = [0, 0, "-l9"]',
        "arm.mount[2]",
        "unknown scalar parameter 'l9'",
    ),
    (
        'mount = [0, 0, "-l1"]',
        "mount = [0, 0, \"__import__('os')\"]",
        "arm.mount[2]",
        "not a number or a product",
    ),
    ('mount = [0, 0, "-l1"]', 'mount = [0, "-l1"]', "arm.mount", "list of 3 entries"),
    (
        "Gp = { value = [1e4, 1e4, 1e4, 100.0, 1e3, 1e3, 1e3]",
        "Gp = { value = [1e4, 1e4, 1e4, 100.0, 1e3, 1e3]",
        "parameters.Gp",
        "must have 7 entries",
    ),
    (
        "Gp = { value = [1e4, 1e4, 1e4, 100.0, 1e3, 1e3, 1e3]",
        "Gp = { value = [1e4, 1e4, 0.0, 100.0, 1e3, 1e3, 1e3]",
        "parameters.Gp[2]",
        "must be > 0",
    ),
    (
        "orientation = { psi = 1, q1 = 1 }",
        "orientation = { psi = 1, q7 = 1 }",
        "end_effector.orientation.q7",
        "unknown key",
    ),
    ('inertia = "I3"', 'inertia = "Gp"', "arm.joint[2].inertia", "is a list"),
    ('mass = "m_u"', 'mass = "m_u"\nthrust = 3', "base.thrust", "unknown key"),
    (
        'next = [0, 0, "-l2"]\nmass = "m2"',
        'mass = "m2"',
        "arm.joint[1].next",
        "missing required key",
    ),
    ("l1 = { value = 0.10,", "Gp_0 = 1.0\nl1 = { value = 0.10,", "parameters.Gp_0", "reserved"),
    (
        'l3 = { value = 0.25, unit = "m", doc = "length of link 3" }',
        'l3 = { value = 0.25, unit = "m", doc = "length of link 3" }\nl4 = 0.1',
        "parameters.l4",
        "never used",
    ),
    (
        '[[arm.joint]]\nname = "q3"',
        '[[arm.joint]]\nname = "q3"\nzero_angle = "pi/zero"',
        "arm.joint[2].zero_angle",
        "not an angle",
    ),
    (
        'name = "q3"\naxis = [0, -1, 0]\n',
        'name = "q3"\naxis = [0, -1, 0]\nnext = [0, 0, 0]\n',
        "arm.joint[2].next",
        "last joint",
    ),
]


@pytest.mark.parametrize("old,new,key,phrase", BROKEN, ids=[b[2] for b in BROKEN])
def test_invalid_description_names_file_and_key(tmp_path, old, new, key, phrase):
    assert old in PAPER
    path = _write(tmp_path, PAPER.replace(old, new, 1))
    with pytest.raises(DescriptionError) as err:
        load_description(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert phrase in message


def test_not_toml(tmp_path):
    path = _write(tmp_path, "[robot\nname = 1")
    with pytest.raises(DescriptionError, match=re.escape(f"{path}: not valid TOML")):
        load_description(path)


def test_duplicate_key_is_a_toml_error(tmp_path):
    path = _write(tmp_path, PAPER.replace("l1 = { value = 0.10,", "l1 = 1.0\nl1 = { value = 0.10,"))
    with pytest.raises(DescriptionError, match="not valid TOML"):
        load_description(path)


def test_unknown_bundled_name():
    with pytest.raises(DescriptionError, match="not a file and not a bundled robot"):
        load_description("no-such-robot")


def test_cli_bad_description_exit_2_and_writes_nothing(tmp_path):
    path = _write(tmp_path, PAPER.replace("m2 = { value = 0.30,", "m2 = { value = 0.0,"))
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "amgen.cli", "generate", "--robot", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert (
        result.stderr.strip()
        == f"amgen: error: {path}: parameters.m2: is a mass (arm.joint[1].mass) and must be > 0, "
        f"got 0.0"
    )
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_user_robot_outside_the_repository(tmp_path):
    """A description anywhere on disk goes through generate, verify and eval (built in a cache)."""
    text = (
        (resources.robots() / "arm4dof.toml")
        .read_text()
        .replace('name = "arm4dof"', 'name = "mine"')
    )
    text = text.replace('mount = ["d_x", 0, "-d_z"]', 'mount = ["d_x", 0.01, "-d_z"]')
    path = _write(tmp_path, text, "mine.toml")
    cli = [sys.executable, "-m", "amgen.cli"]
    out = tmp_path / "gen"
    assert (
        subprocess.run(
            cli + ["generate", "--robot", str(path), "--out", str(out)], check=True
        ).returncode
        == 0
    )
    assert (out / "c" / "am_mine.h").is_file() and (out / "python" / "am_mine.py").is_file()
    result = subprocess.run(
        cli + ["verify", "--robot", str(path), "--states", "30"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout + result.stderr
    from amgen.checks.verify import CHECKS

    assert f"{len(CHECKS)} passed, 0 failed" in result.stdout
