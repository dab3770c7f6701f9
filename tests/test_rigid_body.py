"""Rigid bodies (mass, centre of mass, full inertia tensor) and joint rpy: hand derivations and
the description's checks of the new keys."""

from __future__ import annotations

import subprocess
import sys

import pytest
import sympy as sp
from amgen.derive import derive_model

from amgen.errors import AmgenInputError
from amgen.model.description import load_description

ROBOT = """
[robot]
name = "onelink"

[parameters]
m_u = 2.0
c_x = 0.03
c_y = -0.02
I_zz = 0.05
I_xx = 0.04
I_yy = 0.04
m = 0.3
l = 0.2
Jxx = 0.002
Jyy = 0.003
Jzz = 0.001
Jxy = 0.0001
Jxz = -0.0002
Jyz = 0.0003
g0 = 9.81
Gp = [1, 1, 1, 1, 1]
Gb = [0, 0, 0, 0, 0]
Gd = [0, 0, 0, 0, 0]

[base]
gravity = "g0"
body = { mass = "m_u", com = ["c_x", "c_y", 0], inertia = ["I_xx", "I_yy", "I_zz", 0, 0, 0] }

[arm]
mount = [0, 0, 0]

[[arm.joint]]
name = "q1"
axis = [0, 1, 0]
RPY
body = { mass = "m", com = [0, 0, "-l"], inertia = ["Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz"] }

[end_effector]
offset = [0, 0, "-l"]
orientation = { psi = 1 }
"""


def _model(tmp_path, rpy=""):
    path = tmp_path / "onelink.toml"
    path.write_text(ROBOT.replace("RPY", rpy))
    return derive_model(load_description(path))


def _zero(expr):
    return sp.simplify(sp.expand_trig(expr)) == 0


def test_mass_matrix_by_hand(tmp_path):
    """One link pitching (axis y) below a platform that turns about z, derived by hand.

    Link frame R = Rz(psi) Ry(q1); the yaw rate seen in the link frame is R_y(q1)^T z =
    (-s, 0, c), the pitch rate (0, 1, 0); the centre of mass is at Rz(psi) (-l s, 0, -l c).
    So Mbar[psi, psi] = Jxx s^2 - 2 Jxz s c + Jzz c^2 + m l^2 s^2 + I_zz + m_u (c_x^2 + c_y^2),
    Mbar[psi, q1] = -Jxy s + Jyz c (the velocity columns z x r and y x r are orthogonal),
    Mbar[q1, q1] = Jyy + m l^2; gbar[q1] = d/dq1 (-m g0 l cos q1) = m g0 l sin q1.
    """
    model = _model(tmp_path)
    s = {p.name: p for p in model.symbols.scalars}
    q1 = model.symbols.q[4]
    S, C = sp.sin(q1), sp.cos(q1)
    M = model.dynamics.Mbar
    expected_psi = (
        s["Jxx"] * S**2
        - 2 * s["Jxz"] * S * C
        + s["Jzz"] * C**2
        + s["m"] * s["l"] ** 2 * S**2
        + s["I_zz"]
        + s["m_u"] * (s["c_x"] ** 2 + s["c_y"] ** 2)
    )
    assert _zero(M[3, 3] - expected_psi)
    assert _zero(M[3, 4] - (-s["Jxy"] * S + s["Jyz"] * C))
    assert _zero(M[4, 4] - (s["Jyy"] + s["m"] * s["l"] ** 2))
    assert _zero(model.dynamics.gbar[4] - s["m"] * s["g0"] * s["l"] * S)
    # translation-yaw coupling of the platform's off-centre mass: d/dpsi of m_u Rz(psi) c
    psi = model.symbols.q[3]
    assert _zero(
        M[0, 3]
        - (
            -s["m_u"] * (s["c_x"] * sp.sin(psi) + s["c_y"] * sp.cos(psi))
            + s["m"] * s["l"] * S * sp.sin(psi)
        )
    )


def test_rpy_turns_the_joint_frame(tmp_path):
    """rpy = [0, 0, pi/2] turns the joint frame by 90 deg about z: the axis y becomes the
    platform's -x. At q1 = pi/2 the end-effector is at Rz(pi/2) Ry(pi/2) (0, 0, -l) =
    Rz(pi/2) (-l, 0, 0) = (0, -l, 0) (without the rpy it would be at (-l, 0, 0))."""
    model = _model(tmp_path, 'rpy = [0, 0, "pi/2"]')
    syms = model.symbols
    length = next(p for p in syms.scalars if p.name == "l")
    at = {q: 0 for q in syms.q}
    at[syms.q[4]] = sp.pi / 2
    xi = model.xi.subs(at)
    assert list(xi[:3]) == [0, -length, 0]


@pytest.mark.parametrize(
    "change, key, problem",
    [
        ("Jxy = 0.0001", "arm.joint[0].body.inertia", "not positive semi-definite"),
        (
            'body = { mass = "m", com = [0, 0, "-l"], inertia = ["Jxx", "Jyy"] }',
            "arm.joint[0].body.inertia",
            "must be a list of 6 entries",
        ),
        ("RPY", "arm.joint[0].rpy[2]", "is not an angle"),
    ],
)
def test_bad_rigid_body_keys(tmp_path, change, key, problem):
    text = ROBOT
    if change == "Jxy = 0.0001":
        text = text.replace(change, "Jxy = 0.01")  # |Ixy| > sqrt(Ixx Iyy): not an inertia
    elif change == "RPY":
        text = text.replace("RPY", 'rpy = [0, 0, "quarter"]')
    else:
        full = '["Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz"]'
        text = text.replace(
            f'body = {{ mass = "m", com = [0, 0, "-l"], inertia = {full} }}', change
        )
        text = text.replace("Jzz = 0.001\nJxy = 0.0001\nJxz = -0.0002\nJyz = 0.0003\n", "")
    text = text.replace("RPY", "")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    run = subprocess.run(
        [sys.executable, "-m", "amgen.cli", "verify", "--robot", str(path)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.startswith(f"amgen: error: {path}: {key}: ")
    assert problem in run.stderr


@pytest.mark.parametrize("scale", [1e160, 1e-160])
def test_the_inertia_check_takes_any_magnitude(tmp_path, scale):
    """The tensor check's eigenvalues (closed form) square the entries: at 1e160 a float's
    ``**`` raised OverflowError, a traceback instead of a load (found fuzzing the URDF import).
    Scaled to entries of at most 1 first: the same verdict at any magnitude, the valid tensor
    loads and the one with |Ixy| > sqrt(Ixx Iyy) is refused."""
    for name in ("Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz"):
        assert f"\n{name} = " in ROBOT
    scaled = ROBOT.replace("RPY", "")
    for name, value in (("Jxx", 0.002), ("Jyy", 0.003), ("Jzz", 0.001), ("Jxy", 0.0001)):
        scaled = scaled.replace(f"\n{name} = {value}\n", f"\n{name} = {value * scale!r}\n")
    path = tmp_path / "onelink.toml"
    path.write_text(scaled.replace("Jxz = -0.0002\nJyz = 0.0003", "Jxz = 0.0\nJyz = 0.0"))
    load_description(path)
    valid = path.read_text()
    assert f"Jxy = {0.0001 * scale!r}" in valid
    path.write_text(valid.replace(f"Jxy = {0.0001 * scale!r}", f"Jxy = {0.01 * scale!r}"))
    with pytest.raises(AmgenInputError, match="not positive semi-definite"):
        load_description(path)
