"""The generated forward dynamics (eq. 49 solved for mu_dot by an unrolled sparse LDL^T of Gp M)
and the plant built on it.

References are independent of the code under test: SymPy's exact LU solve for the unrolled
elimination, LAPACK's LU with partial pivoting (numpy.linalg.solve) on the generated M, C mu and
g for the generated function, and a plain RK4 over that LAPACK solve for the plant.
"""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from amgen.codegen.solve import _nothing_in_common, common_factors_pulled, ldl_solve, next_block
from amgen.runtime import loader

EPS = np.finfo(float).eps


def _no_fold(e):
    return e


def _solve_symbolically(A, b):
    """ldl_solve's code evaluated by substitution, in order: x as expressions of A's entries."""
    n = len(b)
    entries = {(i, j): A[i, j] for i in range(n) for j in range(i + 1) if A[i, j] != 0}
    code, x = ldl_solve(entries, list(b), _no_fold)
    values = {}
    for symbol, expr in code:
        values[symbol] = expr.xreplace(values)
    return [sp.simplify(v.xreplace(values)) for v in x], code


def test_unrolled_ldl_solves_exactly_and_touches_only_structural_nonzeros():
    """An arrow matrix with its hub first (index 0 couples to all, the others to 0 only): the
    minimum fill order eliminates the leaves first, so the factorization creates no entry that is
    zero in A (eliminating the hub first would fill the whole matrix), and x equals SymPy's exact
    LU solution."""
    n = 4
    a = sp.symbols("a0:4", positive=True)
    c = sp.symbols("c1:4", real=True)
    b = sp.symbols("b0:4", real=True)
    A = sp.zeros(n)
    for i in range(n):
        A[i, i] = a[i]
    for i in range(1, n):
        A[i, 0] = A[0, i] = c[i - 1]
    x, code = _solve_symbolically(A, b)
    expected = A.LUsolve(sp.Matrix(b))
    assert all(sp.simplify(xi - ei) == 0 for xi, ei in zip(x, expected))
    # leaves first (the hub only once at most one leaf is left): one division per pivot, no
    # product of two leaves' couplings (that would be fill-in)
    edges = {i: {j for j in range(n) if j != i and A[i, j] != 0} for i in range(n)}
    assert next_block(edges, set(range(n)), lambda block: False, dict.fromkeys(range(n), 0)) == (1,)
    for _, expr in code:
        assert not (expr.free_symbols >= {c[0], c[1]}), expr  # no fill between two leaves
    assert sum(1 for _, e in code if e.is_Pow and e.exp == -1) == n


def test_a_coupled_pair_is_one_division_deep():
    """A dense 3x3: the first two indices are a coupled pair, the second pivot's reciprocal
    ``a_00 / det`` of their 2x2 block, computed beside ``1 / a_00`` (point elimination: each
    pivot waits for the one before); x equals SymPy's exact LU solution."""
    n = 3
    entries = sp.symbols("a0:6", real=True)
    A = sp.zeros(n)
    lower = [(i, j) for i in range(n) for j in range(i + 1)]
    for (r, c), e in zip(lower, entries):
        A[r, c] = A[c, r] = e
    b = sp.symbols("b0:3", real=True)
    x, code = _solve_symbolically(A, b)
    expected = A.LUsolve(sp.Matrix(b))
    assert all(sp.simplify(xi - ei) == 0 for xi, ei in zip(x, expected))
    entries = {(i, j): A[i, j] for i, j in lower}
    assert _division_depth(*ldl_solve(entries, list(b), _no_fold)) == 2


def _division_depth(code, x) -> int:
    """The longest chain of dependent divisions in straight-line code, to the outputs x."""
    depth = {}
    for symbol, expr in code:
        inner = max((depth.get(s, 0) for s in expr.free_symbols), default=0)
        depth[symbol] = inner + (1 if expr.is_Pow and expr.exp == -1 else 0)
    return max(depth.get(v, 0) for v in x)


def test_blocks_without_common_neighbours_do_not_wait_for_each_other():
    """The paper robot's pattern of Gp M (x, y, z, psi, q1, q2, q3; z, x, y pivots of parameters
    only; (psi, q1) and (q2, q3) coupled pairs that couple to each other only through x and y):
    z first (no division), the pairs (psi, q1) and (q2, q3) side by side, then (x, y): a chain of
    two dependent divisions (point pivots in minimum fill order, as before: six). The solution
    matches LAPACK's on a random SPD matrix of that pattern."""
    lower = [(3, 0), (4, 0), (5, 0), (6, 0), (3, 1), (4, 1), (5, 1), (6, 1), (5, 2), (6, 2)]
    lower += [(4, 3), (6, 5)]
    n, rng = 7, np.random.default_rng(4)
    B = rng.normal(size=(n, n))
    value = B @ B.T + n * np.eye(n)
    prepared = {(k, k): sp.Symbol(f"k[{k}]", real=True) for k in range(3)}
    A = {(i, i): prepared.get((i, i), sp.Symbol(f"a{i}{i}", real=True)) for i in range(n)}
    A.update({(i, j): sp.Symbol(f"a{i}{j}", real=True) for i, j in lower})
    folded = {}

    def fold(e):
        if not e.is_Atom and all(v.name.startswith("k[") for v in e.free_symbols):
            return folded.setdefault(e, sp.Symbol(f"k[{n + len(folded)}]", real=True))
        return e

    b = sp.symbols("b0:7", real=True)
    code, x = ldl_solve(A, list(b), fold)
    assert _division_depth(code, x) == 2
    dense = np.zeros((n, n))
    for i, j in A:
        dense[i, j] = dense[j, i] = value[i, j]
    rhs = rng.normal(size=n)
    values = {s: dense[int(s.name[1]), int(s.name[2])] for s in A.values() if s.name[0] == "a"}
    values.update({sp.Symbol(f"k[{k}]", real=True): dense[k, k] for k in range(3)})
    values.update(dict(zip(b, rhs)))
    for expr, symbol in [(e, s) for e, s in folded.items()] + [(e, s) for s, e in code]:
        values[symbol] = float(expr.xreplace(values))
    solution = np.array([values[v] for v in x])
    assert np.allclose(solution, np.linalg.solve(dense, rhs), rtol=1e-12, atol=0)


def test_constant_pivots_cost_no_division():
    """A diagonal entry that depends on parameters only (the platform's translational mass plus
    Gd) is a prepared constant: its reciprocal is folded (here by a fold that marks them), so the
    code divides only by the state-dependent pivots."""
    m, s = sp.Symbol("k[0]", real=True), sp.Symbol("s", real=True)
    A = {(0, 0): m, (1, 0): s, (1, 1): s * s + 2}
    folded = []

    def fold(e):
        if not e.is_Atom and all(v.name.startswith("k[") for v in e.free_symbols):
            folded.append(e)
            return sp.Symbol(f"k[{len(folded)}]", real=True)
        return e

    code, _ = ldl_solve(A, [sp.Symbol("b0"), sp.Symbol("b1")], fold)
    assert 1 / m in folded
    divisions = [e for _, e in code if e.is_Pow and e.exp == -1]
    assert len(divisions) == 1 and divisions[0].base != m


@pytest.fixture(scope="module")
def paper_python():
    from amgen.model.description import load_description

    return loader.python_module(load_description("paper"))


def _edge_states(n, rng, count=200):
    """Angles at and near +-pi (the edges of random_states' domain, where the arm is folded or
    stretched), platform far away, velocities up to 10x the hardware limits (18 m/s, 4.71 rad/s)
    and commands of the same size."""
    q = np.concatenate(
        [rng.uniform(-100, 100, (count, 3)), rng.choice([-np.pi, np.pi, 0.0], (count, n - 3))],
        axis=1,
    )
    q[count // 2 :, 3:] += rng.uniform(-1e-3, 1e-3, (count - count // 2, n - 3))
    scale = np.array([180.0, 180.0, 180.0, 26.0] + [47.1] * (n - 4))
    mu = rng.uniform(-1, 1, (count, n)) * scale
    mu_ref = rng.uniform(-1, 1, (count, n)) * scale
    return q, mu, mu_ref


@pytest.mark.parametrize("name", ["paper", "arm4dof", "borinot"])
def test_gp_m_is_symmetric_positive_definite_so_ldl_needs_no_pivoting(name):
    """The factorization's premise, numerically at the domain's edges and at random states: Gp M
    is symmetric (to rounding, 1e-14 relative: M's entries are a few products of O(1) values) and
    its smallest eigenvalue is positive; so is every pivot of the elimination (a Schur
    complement's smallest eigenvalue is at least A's), so no row exchange is ever needed. M
    itself is not symmetric (Gp is not a multiple of I)."""
    from amgen.model.description import load_description

    desc = load_description(name)
    mod = loader.python_module(desc)
    pp = mod.prepare()
    Gp = np.array(pp.params["Gp"])
    q, _, _ = _edge_states(desc.n, np.random.default_rng(0))
    M = mod.mass_matrix(q, pp)
    A = Gp[None, :, None] * M
    assert np.max(np.abs(M - np.swapaxes(M, 1, 2))) > 1e-6 * np.max(np.abs(M))
    assert np.max(np.abs(A - np.swapaxes(A, 1, 2))) <= 1e-14 * np.max(np.abs(A))
    symmetric = (A + np.swapaxes(A, 1, 2)) / 2
    assert np.min(np.linalg.eigvalsh(symmetric)) > 0


@pytest.mark.parametrize("name", ["paper", "arm4dof", "borinot"])
def test_forward_dynamics_solves_eq_49_at_the_edges_of_the_domain(name):
    """mu_dot satisfies mu_ref = M mu_dot + C mu + g against LAPACK's pivoted LU on the generated
    M, C mu and g, at folded/stretched arms and velocities 10x the limits. Tolerance: a backward
    stable solve of A x = b errs by at most ~n eps cond(A) relative to |x| plus the rounding of b
    itself (eps times the largest term it sums, |Gp mu_ref| + |Gp C mu| + |Gp g|, times |A^-1|);
    factor 100 over that bound for the unrolled arithmetic (measured: the error stays below 4e-4
    of the bound without the factor; cond(Gp M) ~ 1e3, set by Gd; a wrong term errs by O(1))."""
    from amgen.model.description import load_description

    desc = load_description(name)
    mod = loader.python_module(desc)
    pp = mod.prepare()
    n, Gp = desc.n, np.array(pp.params["Gp"])
    q, mu, mu_ref = _edge_states(n, np.random.default_rng(1))
    mu_dot = mod.forward_dynamics(q, mu, mu_ref, pp)
    M, C_mu, g = mod.mass_matrix(q, pp), mod.coriolis_mu(q, mu, pp), mod.gravity(q, pp)
    for i in range(len(q)):
        A, b = Gp[:, None] * M[i], Gp * (mu_ref[i] - C_mu[i] - g[i])
        expected = np.linalg.solve(A, b)
        inverse = np.linalg.norm(np.linalg.inv(A), 2)
        terms = np.linalg.norm(Gp * (np.abs(mu_ref[i]) + np.abs(C_mu[i]) + np.abs(g[i])))
        bound = 100 * EPS * (n * np.linalg.cond(A) * np.linalg.norm(expected) + inverse * terms)
        assert np.linalg.norm(mu_dot[i] - expected) <= bound, (i, q[i])


def test_forward_dynamics_batch_equals_single_states(paper_python):
    """The batch path is the same arithmetic elementwise: identical to the last bit."""
    mod = paper_python
    pp = mod.prepare()
    q, mu, mu_ref = _edge_states(7, np.random.default_rng(2), count=20)
    batch = mod.forward_dynamics(q, mu, mu_ref, pp)
    for i in range(len(q)):
        assert np.array_equal(batch[i], mod.forward_dynamics(q[i], mu[i], mu_ref[i], pp))


def _rk4_reference(mod, pp, q, mu, command, T0, substeps):
    """The plant as it was before the generated solve: RK4 over numpy's LU solve of eq. 49."""
    n = len(q)

    def f(x):
        _, _, M, C_mu, g, q_dot = mod.fused_terms(x[:n], x[n:], pp)
        return np.concatenate([q_dot, np.linalg.solve(M, command - C_mu - g)])

    x, h = np.concatenate([q, mu]), T0 / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:n], x[n:]


def test_c_and_python_plants_match_an_independent_rk4(paper, paper_python):
    """One period of the C plant and of the Python plant (both on forward_dynamics) against RK4
    over LAPACK's solve, at states near the edges: the two generated plants agree to the last bit
    (same operations in the same order); against the reference the difference is rounding
    propagated through 4 x 10 evaluations, bounded by 1e-11 relative to the state (each solve
    errs by ~cond(A) eps ~ 1e-13 here, cond(Gp M) ~ 1e3)."""
    mod = paper_python
    pp = mod.prepare()
    control = loader.CControl(paper)
    cpp = loader.CModel(paper).prepare(paper.defaults())
    python_control = loader.python_module(paper, "control")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = np.concatenate([rng.uniform(-10, 10, 3), rng.uniform(-np.pi, np.pi, 4)])
        mu = rng.uniform(-1, 1, 7) * np.array([18, 18, 5, 2.6, 4.71, 4.71, 4.71])
        mu_ref, delta = rng.uniform(-1, 1, 7), rng.uniform(-0.1, 0.1, 7)
        qc, muc = control.plant_step(cpp, mu_ref, delta, 0.1, 10, q, mu)
        qp, mup = python_control.plant_step(pp, mu_ref, delta, 0.1, 10, q, mu)
        assert np.array_equal(qc, qp) and np.array_equal(muc, mup)
        qr, mur = _rk4_reference(mod, pp, q, mu, mu_ref + delta, 0.1, 10)
        scale = np.max(np.abs(np.concatenate([qr, mur])))
        assert np.max(np.abs(np.concatenate([qc - qr, muc - mur]))) <= 1e-11 * scale


def _stage_trig(control, n, angles, x, d):
    """The plant's sines and cosines at a stage ``x + d`` (angles only), from its step's at x."""
    x0 = [0.0] * (2 * n)
    k = [0.0] * (2 * n)
    for i, xi, di in zip(angles, x, d):
        x0[i], k[i] = xi, di
    _, sc = control._stage(x0, control.angle_trig(x0), 1.0, k)
    return [sc[i] for i in angles], [sc[n + i] for i in angles]


def test_plant_stage_trigonometry_is_that_of_the_exact_angle(paper):
    """The RK4 stages' sines and cosines (angle-addition identities on the step's libm values,
    with the Taylor series of sin d and 1 - cos d for increments |d| <= 1/32) against those of the
    exact sum x + d (mpmath, 120 bits), at 8,000 random angles in [-10, 10] and increments over
    the whole range and near 0: within 3 ulps of the value where |value| > 1/32 (2.0 measured:
    libm's ulp on the step's values plus two roundings) and within 2.5e-16 absolute everywhere
    (1.1e-16 measured; near a zero the step's value's own ulp dominates). libm at the rounded
    stage angle, the plant's trigonometry before, is up to 8.9e-16 away from the exact sum's
    here, as the angle's rounding moves it (so this bound also shows that the identities are
    used). A larger increment takes libm at the stage angle, bit for bit."""
    import mpmath

    mpmath.mp.prec = 120
    loader.python_module(paper)  # the control module imports the model module
    control = loader.python_module(paper, "control")
    n, angles = paper.n, list(range(3, paper.n))  # psi and the joints: the plant's angles
    rng = np.random.default_rng(5)
    worst_ulps = worst_abs = 0.0
    for t in range(2000):
        x = rng.uniform(-10, 10, len(angles))
        shrink = rng.uniform(0, 1, len(angles)) ** 6 if t % 2 else 1.0  # also near 0
        d = rng.uniform(-1, 1, len(angles)) / 32 * shrink
        sines, cosines = _stage_trig(control, n, angles, x, d)
        for xi, di, s, c in zip(x, d, sines, cosines):
            exact = mpmath.mpf(float(xi)) + mpmath.mpf(float(di))
            for value, reference in ((s, mpmath.sin(exact)), (c, mpmath.cos(exact))):
                error, size = float(abs(mpmath.mpf(value) - reference)), abs(float(reference))
                worst_abs = max(worst_abs, error)
                if size > 1 / 32:
                    worst_ulps = max(worst_ulps, error / np.spacing(size))
    assert worst_ulps <= 3 and worst_abs <= 2.5e-16, (worst_ulps, worst_abs)
    x, d = [0.5, -2.0, 3.0, 7.0], [0.01, -0.02, 0.03125000000000001, -0.5]
    sines, cosines = _stage_trig(control, n, angles, x, d)
    stage = [xi + di for xi, di in zip(x, d)]
    assert sines[2:] == [math.sin(a) for a in stage[2:]]  # past the limit: libm, bit for bit
    assert cosines[2:] == [math.cos(a) for a in stage[2:]]


_STEP = 0.03125  # AM_ANGLE_STEP of the C plant
_AROUND = [s * math.nextafter(_STEP, b) for s in (1, -1) for b in (0, 1)]  # 1 ulp either side


@settings(max_examples=3000, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([_STEP, -_STEP, 0.0, -0.0, 5e-324, *_AROUND])
    | st.floats(0.03, 0.0325)
    | st.floats(-0.0325, -0.03)
)
def test_squaring_the_increment_decides_as_its_magnitude_does(d):
    """The Python stage tests ``d * d <= 2^-10`` where the C stage tests ``|d| <= 2^-5``: the same
    choice for every double (else the two plants' bits part), at and around the limit too."""
    assert (d * d <= _STEP * _STEP) == (abs(d) <= _STEP)


def test_the_python_stage_takes_the_series_up_to_the_c_stages_limit(paper):
    """At |d| = 2^-5 the stage's sines and cosines come from the series, one ulp beyond it from
    libm (so the Python stage's limit is the C stage's AM_ANGLE_STEP, not a neighbour of it)."""
    loader.python_module(paper)
    control = loader.python_module(paper, "control")
    n, angles, x = paper.n, list(range(3, paper.n)), [0.5, -2.0, 3.0, 7.0]
    for d in ([_STEP, -_STEP, _STEP, -_STEP], _AROUND):
        sines, cosines = _stage_trig(control, n, angles, x, d)
        for xi, di, s_, c_ in zip(x, d, sines, cosines):
            z = di * di
            sin_d = di + di * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0)))
            ver_d = z * (0.5 + z * (-1.0 / 24.0 + z * (1.0 / 720.0 + z * (-1.0 / 40320.0))))
            s, c = math.sin(xi), math.cos(xi)
            series = (s + (c * sin_d - s * ver_d), c - (s * sin_d + c * ver_d))
            libm = (math.sin(xi + di), math.cos(xi + di))
            assert (s_, c_) == (series if abs(di) <= _STEP else libm), (xi, di)


def test_plant_substeps_carry_sines_and_cosines_close_to_libm(paper):
    """A plant step takes libm's sines and cosines at its start only; each RK4 substep hands its
    result's, from the identities of its final increment, to the next. After each of 10 substeps
    they stay within 4.7e-15 of libm's at the substep's state: each identity is within 2.5e-16 of
    the exact sum's value (the test above) and the state's rounding moves the angle by at most
    half an ulp (2.2e-16 for |angle| < 4, the states here), so the drift over 10 carries is
    bounded by 10 x 4.7e-16 = 4.7e-15 (9.4e-16 measured). A carry of a wrong increment (h instead
    of h / 6) is off by 0.14."""
    loader.python_module(paper)  # the control module imports the model module
    control = loader.python_module(paper, "control")
    pp = loader.python_module(paper).prepare()
    n, angles = paper.n, range(3, paper.n)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(20):
        x = [*rng.uniform(-10, 10, 3), *rng.uniform(-np.pi, np.pi, 4)]
        x += list(rng.uniform(-1, 1, n) * np.array([18, 18, 5, 2.6, 4.71, 4.71, 4.71]))
        command = list(rng.uniform(-1, 1, n))
        sc = control.angle_trig(x)
        for _ in range(10):
            x, sc = control._rk4_step(pp.k, command, x, sc, 0.01, True)
            for i in angles:
                worst = max(worst, abs(sc[i] - math.sin(x[i])), abs(sc[n + i] - math.cos(x[i])))
    assert worst <= 4.7e-15, worst


def test_c_and_python_plants_agree_to_the_bit_on_both_sides_of_the_angle_step(robot):
    """Every bundled robot's C plant and its Python twin, slow (every stage by the identities)
    and fast (every angle's stage increments past 1/32 rad, by libm), at a yaw of 64 pi where
    the two branches' values differ in the last bits: the same bits, and both solve eq. 49 as
    the independent RK4 does (1e-11 relative, as above). hextilt's plant forms the sines and
    cosines of sums of joint angles by the identities too."""
    mod = loader.python_module(robot)
    pp = mod.prepare()
    control = loader.CControl(robot)
    cpp = loader.CModel(robot).prepare(robot.defaults())
    python_control = loader.python_module(robot, "control")
    n = robot.n
    rng = np.random.default_rng(11)
    q = np.concatenate([rng.uniform(-1, 1, 3), [0.4 + 64 * np.pi], rng.uniform(-1, 1, n - 4)])
    mu_ref = rng.uniform(-0.3, 0.3, n)
    for rate in (0.5, 20.0):  # h = 0.01 s: increments 0.0025-0.005 rad, then 0.1-0.2 rad
        mu = np.concatenate([[0.2, 0.1, -0.1], rate * np.sign(rng.uniform(-1, 1, n - 3))])
        qc, muc = control.plant_step(cpp, mu_ref, np.zeros(n), 0.1, 10, q, mu)
        qp, mup = python_control.plant_step(pp, mu_ref, np.zeros(n), 0.1, 10, q, mu)
        assert np.array_equal(qc, qp) and np.array_equal(muc, mup)
        qr, mur = _rk4_reference(mod, pp, q, mu, mu_ref, 0.1, 10)
        scale = np.max(np.abs(np.concatenate([qr, mur])))
        assert np.max(np.abs(np.concatenate([qc - qr, muc - mur]))) <= 1e-11 * scale


T = sp.symbols("t0:4", real=True)
_factors = st.one_of(
    st.tuples(st.sampled_from(T), st.sampled_from([1, 1, 2, 3, -1])).map(lambda p: p[0] ** p[1]),
    st.sampled_from(
        [sp.sin(T[0]), T[1] + T[2], T[1] - T[2], -T[0] - T[3], 2 * T[3] + 2, T[0] * T[1] - 1]
        + [sp.sqrt(2), T[0] * (T[2] + 3) + T[1]]
    ),
)
_terms = st.tuples(
    st.sampled_from([1, 1, 1, -1, 2, -2, 3, 4, -6, sp.Rational(1, 2), sp.Float(0.25)]),
    st.lists(_factors, max_size=3),
).map(lambda p: sp.Mul(p[0], *p[1]))


@settings(max_examples=400, deadline=None)
@given(st.lists(_terms, min_size=1, max_size=5).map(lambda terms: sp.Add(*terms)))
def test_common_factors_are_pulled_as_factor_terms_pulls_them(e):
    """The shortcut for sums with nothing in common gives ``sp.factor_terms``'s result on random
    sums of products (symbols at powers, denominators, nested sums, functions, surds, rational
    and floating-point coefficients), those it decides itself and those it hands over; anything
    but a sum stays as it is."""
    assert common_factors_pulled(e) == (sp.factor_terms(e) if e.is_Add else e)


@pytest.mark.parametrize(
    "e,alone",
    [
        (T[0] * T[1] + T[2], True),
        (2 * T[0] - 3 * T[1] ** 2 + 1, True),
        (-T[0] - T[1], False),  # a common sign
        (2 * T[0] + 4 * T[1], False),  # a common integer
        (T[0] * T[1] + T[0] * T[2], False),  # a common symbol
        (T[0] / T[1] + T[2], False),  # a denominator (handed over; factor_terms keeps this one)
        (T[0] * (T[1] + T[2]) + T[3], True),  # a nested sum with nothing in common
        (T[0] * (T[1] - T[2]) ** 2 - T[3] * (T[1] * (T[2] + 1) + T[0]), True),
        (T[0] * (2 * T[1] + 2 * T[2]) + T[3], False),  # a common integer in the nested sum
        (T[0] * (-T[1] - T[2]) + T[3], False),  # a common sign in the nested sum
        (T[0] * (T[1] + T[2]) + T[3] * (T[1] + T[2]), False),  # a common sum
        (T[0] * (T[1] / T[2] + 1) + T[3], False),  # a denominator in the nested sum
    ],
)
def test_only_sums_with_provably_nothing_in_common_skip_factor_terms(e, alone):
    assert _nothing_in_common(e.args) is alone
    assert common_factors_pulled(e) == sp.factor_terms(e)
