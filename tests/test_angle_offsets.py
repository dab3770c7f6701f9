"""Joints whose angle carries a constant that is not a multiple of pi: a ``zero_angle`` of 0.3 rad,
or a fixed ``rpy`` rotation about the joint's own axis (URDF arms have them: so100's ``-1.8``).

Such a constant is a change of the joint's coordinate, ``q2 -> q2 + 0.3``. It must not change what
the regressor can identify (eqs. 49, 51-53): the same number of base parameters as the robot
without it, each a function of the physical parameters alone (no sine or cosine of the constant),
and ``Y theta`` equal to ``M mu_dot + C mu + g``. With the constant as a floating-point number, the
sines and cosines of it did not cancel (``sin^2 + cos^2 - 1`` about 1e-17 instead of 0): so100 had
3753 base parameters instead of 600, and took 49 s to generate instead of 19.5 s.
"""

import numpy as np
import pytest
import sympy as sp
from amgen.derive import derive_model
from amgen.derive.regressor import _shifts
from amgen.derive.simplify import trigonometric_atoms

from amgen.model.description import load_description
from amgen.model.parameters import parameter_vector

a, b, c = sp.symbols("a b c", real=True)

# the paper robot's q2 (axis -y), with a constant on its angle
JOINT = 'name = "q2"\naxis = [0, -1, 0]\n'
OFFSETS = {
    "zero_angle": JOINT + "zero_angle = 0.3\n",
    "rpy about the axis": JOINT + "rpy = [0, -0.3, 0]\n",
}


def test_shifts_are_the_constants_each_coordinate_carries():
    atoms = {
        sp.sin(a - sp.Rational(9, 5)),
        sp.cos(a + b + c - sp.Rational(14, 5) + sp.pi / 2),  # both constants, and a multiple of pi
        sp.sin(c - 1),
        sp.cos(b),
        sp.cos(sp.Rational(1, 3)),  # a fixed rotation's constant: not a coordinate's
    }
    shifts = _shifts(atoms, (a, b, c))
    assert {q: shift for q, (_, shift) in shifts.items()} == {a: sp.Rational(-9, 5), c: -1}
    assert all(phi.name == f"{q.name}~" for q, (phi, _) in shifts.items())


@pytest.mark.parametrize(
    "atoms",
    [
        {sp.sin(a), sp.cos(a + b)},  # no constant
        {sp.sin(a - 1), sp.sin(a)},  # a's constant differs between angles: no shift fits
        {sp.sin(a * b + 1)},  # not a sum of coordinates
    ],
)
def test_no_shifts_where_none_fit(atoms):
    assert _shifts(atoms, (a, b)) == {}


@pytest.fixture(scope="module")
def plain():
    return derive_model("paper")


def _offset_model(tmp_path, text: str):
    source = load_description("paper").path.read_text()
    assert source.count(JOINT) == 1
    path = tmp_path / "offset.toml"
    path.write_text(source.replace(JOINT, text))
    return derive_model(load_description(path))


def _numeric(expressions, model, values):
    """The matrices' entries as numbers at the description's defaults and the given state."""
    syms = model.symbols
    desc = model.description
    substitution = dict(zip(syms.parameters, parameter_vector(desc, desc.defaults())))
    substitution.update(values)
    return [np.array(m.xreplace(substitution).evalf(30), dtype=float) for m in expressions]


@pytest.mark.parametrize("kind", sorted(OFFSETS))
def test_an_angle_offset_leaves_the_base_parameters_as_they_are(tmp_path, plain, kind):
    model = _offset_model(tmp_path, OFFSETS[kind])
    reg, ref, syms = model.regressor, model.reference, model.symbols
    assert len(reg.theta) == len(plain.regressor.theta)
    assert not any(e.has(sp.Float) for e in (*ref.M, *ref.g, *reg.Y))  # exact throughout
    assert not trigonometric_atoms(list(reg.theta))  # no sine or cosine of the constant in theta
    shifted = {f.args[0] for f in trigonometric_atoms(list(reg.Y))}
    assert syms.q[5] - sp.Rational(3, 10) in shifted or syms.q[5] + sp.Rational(3, 10) in shifted
    rng = np.random.default_rng(1)
    for _ in range(3):
        state = dict(zip(syms.q, rng.uniform(-3, 3, 7)))
        state.update(zip(syms.mu, rng.uniform(-1, 1, 7)))
        state.update(zip(syms.mu_dot, rng.uniform(-1, 1, 7)))
        M, C_mu, g, Y, theta = _numeric([ref.M, ref.C_mu, ref.g, reg.Y, reg.theta], model, state)
        mu_dot = np.array([float(state[s]) for s in syms.mu_dot])
        model_side = M @ mu_dot + C_mu.ravel() + g.ravel()
        # 30-digit evaluation, then one rounding per entry and the products: 1e-12 of the scale
        assert np.allclose(
            (Y @ theta).ravel(), model_side, rtol=0, atol=1e-12 * np.abs(model_side).max()
        )
