"""Self-checks of the CasADi derivation (amgen.checks.casadi_model), independent of the SymPy code.

Each check compares against something that is not the CasADi derivation itself: a structural
property of Lagrangian mechanics, a finite difference, or the paper's closed forms (eqs. 6-8).
"""

import subprocess

import numpy as np
import pytest

from amgen.checks.casadi_model import CasadiModel, generate_c
from amgen.model.description import load_description

H = 1e-6  # central-difference step


@pytest.fixture(scope="module")
def desc():
    return load_description("paper")


@pytest.fixture(scope="module")
def model(desc):
    return CasadiModel(desc)


def random_states(n, count=5, seed=0):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, n), rng.normal(size=n)) for _ in range(count)]


def skew_residual(A):
    return np.max(np.abs(A + A.T))


def test_sizes_and_parameter_vector(model, desc):
    assert (model.n, model.m) == (7, 4)
    assert model.parameter_names[-3:] == ["Gp", "Gb", "Gd"]
    p = model.parameter_vector(desc.defaults())
    assert p.size == len(model.parameter_names) - 3 + 3 * model.n
    assert np.array_equal(model.parameter_vector({}), p)
    with pytest.raises(KeyError):
        model.parameter_vector({"not_a_parameter": 1.0})
    with pytest.raises(ValueError):
        model.parameter_vector({"Gp": [1.0, 2.0]})


def test_mass_matrix_bar_symmetric_positive_definite(model):
    for q, mu in random_states(model.n):
        Mbar = model.evaluate(q, mu, {})["Mbar"]
        assert np.allclose(Mbar, Mbar.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(Mbar).min() > 1e-4


def test_translational_block_is_total_mass(model, desc):
    d = desc.defaults()
    total = d["m_u"] + d["m1"] + d["m2"] + d["m3"]
    for q, mu in random_states(model.n):
        Mbar = model.evaluate(q, mu, {})["Mbar"]
        assert np.allclose(Mbar[:3, :3], total * np.eye(3), rtol=0, atol=1e-12)


def test_christoffel_matches_lagrangian(model):
    for q, mu in random_states(model.n):
        r = model.evaluate(q, mu, {})
        qdot = r["T"] @ mu
        assert np.allclose(r["Cbar"] @ qdot, r["Cbar_qdot"], rtol=1e-10, atol=1e-12)
        # the exported Function, at another velocity 2 qdot = T (2 mu)
        f = model.functions()["coriolis_bar_qdot"]
        lagrangian = model.evaluate(q, 2 * mu, {})["Cbar_qdot"]
        exported = np.array(f(q, 2 * qdot, model.parameter_vector({}))).ravel()
        assert np.allclose(exported, lagrangian, rtol=1e-10, atol=1e-12)


def test_mbar_dot_minus_two_cbar_is_skew(model):
    """Mbar_dot by central differences along q_dot (not AD)."""
    f = model.functions()["mass_matrix_bar"]
    p = model.parameter_vector({})
    for q, mu in random_states(model.n):
        r = model.evaluate(q, mu, {})
        qdot = r["T"] @ mu
        Mbar_dot = (np.array(f(q + H * qdot, p)) - np.array(f(q - H * qdot, p))) / (2 * H)
        assert skew_residual(Mbar_dot - 2 * r["Cbar"]) < 1e-7
        assert skew_residual(r["Cbar"]) > 1e-3  # the property is not trivially met


def test_reference_velocity_model_passivity(model, desc):
    """Eq. 50: Gp (M_dot - 2 C) + 2 Gb is skew, with M_dot by central differences along T mu."""
    rng = np.random.default_rng(1)
    n = model.n
    gains = {g: rng.uniform(0.5, 2.0, n).tolist() for g in ("Gp", "Gb", "Gd")}
    f = model.functions()["mass_matrix"]
    p = model.parameter_vector(gains)
    Gp, Gb = np.diag(gains["Gp"]), np.diag(gains["Gb"])
    for q, mu in random_states(n):
        r = model.evaluate(q, mu, gains)
        qdot = r["T"] @ mu
        M_dot = (np.array(f(q + H * qdot, p)) - np.array(f(q - H * qdot, p))) / (2 * H)
        assert skew_residual(Gp @ (M_dot - 2 * r["C"]) + 2 * Gb) < 1e-7
        assert np.allclose(r["C_mu"], r["C"] @ mu, rtol=1e-12, atol=1e-14)


def test_transformation_and_task_jacobian_by_finite_differences(model):
    for q, mu in random_states(model.n):
        r = model.evaluate(q, mu, {})
        qdot = r["T"] @ mu
        plus, minus = model.evaluate(q + H * qdot, mu, {}), model.evaluate(q - H * qdot, mu, {})
        assert np.allclose((plus["T"] - minus["T"]) / (2 * H), r["T_dot"], atol=1e-8)
        assert np.allclose((plus["xi"] - minus["xi"]) / (2 * H), r["J"] @ mu, atol=1e-8)
        c, s = np.cos(q[3]), np.sin(q[3])
        assert np.allclose(r["T"][:2, :2], [[c, -s], [s, c]]) and np.allclose(
            r["T"][2:, 2:], np.eye(5)
        )


def test_end_effector_matches_paper_closed_form(model, desc):
    d = desc.defaults()
    l1, l2, l3 = d["l1"], d["l2"], d["l3"]
    for q, mu in random_states(model.n, count=10):
        x, y, z, psi, q1, q2, q3 = q
        reach = l2 * np.sin(q2) + l3 * np.sin(q2 + q3)
        expected = [
            x + np.cos(psi + q1) * reach,
            y + np.sin(psi + q1) * reach,
            z - l1 - l2 * np.cos(q2) - l3 * np.cos(q2 + q3),
            psi + q1,
        ]
        assert np.allclose(model.evaluate(q, mu, {})["xi"], expected, rtol=0, atol=1e-12)


def test_potential_energy_matches_paper_mass_points(model, desc):
    """U from the heights of p1, p2, p3 (eqs. 6-8), which the end-effector test does not see."""
    d = desc.defaults()
    l1, l2, l3 = d["l1"], d["l2"], d["l3"]
    for q, mu in random_states(model.n):
        z, q2, q3 = q[2], q[5], q[6]
        heights = [
            z,
            z - l1,
            z - l1 - l2 * np.cos(q2),
            z - l1 - l2 * np.cos(q2) - l3 * np.cos(q2 + q3),
        ]
        masses = [d["m_u"], d["m1"], d["m2"], d["m3"]]
        r = model.evaluate(q, mu, {})
        assert np.isclose(
            r["potential_energy"], d["g0"] * np.dot(masses, heights), rtol=0, atol=1e-12
        )
        assert np.allclose(r["gbar"][[0, 1, 3, 4]], 0, atol=1e-14)
        assert np.isclose(r["gbar"][2], d["g0"] * sum(masses))


def test_generated_c_compiles(model, tmp_path):
    path = generate_c(model, tmp_path, "paper_cas_")
    header = path.with_suffix(".h")
    assert path.is_file() and header.is_file()
    text = header.read_text()
    for name in model.functions():
        assert f"paper_cas_{name}(" in text
    obj = tmp_path / "paper_cas.o"
    result = subprocess.run(
        ["gcc", "-c", "-O2", str(path), "-o", str(obj)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert obj.is_file()
