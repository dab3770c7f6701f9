"""References: the safe expression parser, trajectory derivatives, closest points on paths."""

import math

import numpy as np
import pytest
import sympy

from amgen.control.references import (
    PathReference,
    PositionReference,
    TrajectoryReference,
    make_reference,
    parse_expression,
    symbol,
)
from amgen.errors import AmgenInputError

WHERE = "x.toml: reference.xi_d[0]"
PAPER_TRAJECTORY = [
    "4*sin(0.35*t) + 2",
    "8*sin(0.175*t) - 1",
    "0.5*sin(0.525*t) + 7",
    "atan2(dy, dx)",
]
PAPER_PATH = {
    "kind": "path",
    "p": ["8*sin(12*s) + 3", "6*cos(12*s) + 12", "0.5*cos(60*s) + 10"],
    "orientation": "atan2(dy, dx)",
    "speed": 1.5,
}
FIGURE_EIGHT = {
    "kind": "path",
    "p": ["5*sin(s)", "5*sin(s)*cos(s)", "2"],
    "orientation": "atan2(dy, dx)",
    "speed": 1.5,
}


def wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


# --------------------------------------------------------------------------------------------
# The parser

REJECTED = [
    ("__import__('os')", "__import__"),
    ("__import__('os').system('touch PWNED')", "not allowed"),
    ("t.real", "attribute access"),
    ("os.system", "attribute access"),
    ("().__class__", "attribute access"),
    ("x + 1", "unknown name 'x'"),
    ("e", "unknown name 'e'"),
    ("lambda: 1", "a lambda"),
    ("(lambda: 1)()", "not allowed"),
    ("t[0]", "a subscript"),
    ("'abc'", "a string"),
    ("sin('t')", "a string"),
    ("2^t", "use ** for powers"),
    ("t if t else 1", "a conditional"),
    ("t < 1", "a comparison"),
    ("[t]", "a list"),
    ("sin", "is a function"),
    ("sin(t, t)", "takes 1 argument"),
    ("atan2(t)", "takes 2 arguments"),
    ("sin(t=1)", "no keywords"),
    ("abs(t)", "only sin, cos, tan, atan, atan2, sqrt, exp may be called"),
    ("3 t", "not a valid expression"),
    ("1/0", "division by zero"),
    ("9**9**9", "not a finite real number"),
    ("sqrt(-1)", "not real"),
    ("", "empty expression"),
    ("t" + " + t" * 300, "longer than"),
]


@pytest.mark.parametrize("text,phrase", REJECTED, ids=[r[0][:30] for r in REJECTED])
def test_parser_rejects(text, phrase):
    with pytest.raises(AmgenInputError) as err:
        parse_expression(text, {"t"}, WHERE)
    message = str(err.value)
    assert message.startswith(f"{WHERE}: "), message
    assert phrase in message
    if text.strip() and len(text) < 100:
        assert repr(text.strip()) in message or text.strip() in message  # names the offending text


def test_parser_never_executes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for text in ["__import__('os').system('touch pwned')", "open('pwned', 'w')", "exec('open(1)')"]:
        with pytest.raises(AmgenInputError):
            parse_expression(text, {"t"}, WHERE)
    assert not (tmp_path / "pwned").exists()


def test_parser_rejects_non_strings():
    for value in [True, None, [1], float("nan"), float("inf")]:
        with pytest.raises(AmgenInputError, match=r"^x\.toml: reference\.xi_d\[0\]: "):
            parse_expression(value, {"t"}, WHERE)


def test_parser_accepts_the_papers_expressions():
    t, s, dx, dy = (symbol(n) for n in ("t", "s", "dx", "dy"))
    cases = [
        ("4*sin(0.35*t) + 2", {"t"}, 4 * sympy.sin(sympy.Rational(7, 20) * t) + 2),
        ("8*sin(0.175*t) - 1", {"t"}, 8 * sympy.sin(sympy.Rational(7, 40) * t) - 1),
        ("0.5*sin(0.525*t) + 7", {"t"}, sympy.sin(sympy.Rational(21, 40) * t) / 2 + 7),
        ("8*sin(12*s) + 3", {"s"}, 8 * sympy.sin(12 * s) + 3),
        ("6*cos(12*s) + 12", {"s"}, 6 * sympy.cos(12 * s) + 12),
        ("0.5*cos(60*s) + 10", {"s"}, sympy.cos(60 * s) / 2 + 10),
        ("atan2(dy, dx)", {"dx", "dy"}, sympy.atan2(dy, dx)),
        ("-pi/3", set(), -sympy.pi / 3),
        ("3*pi/4", set(), 3 * sympy.pi / 4),
        ("0.5*pi", set(), sympy.pi / 2),
        (
            "sqrt(t**2 + 1) * exp(-t) + tan(t) - atan(+t)",
            {"t"},
            sympy.sqrt(t**2 + 1) * sympy.exp(-t) + sympy.tan(t) - sympy.atan(t),
        ),
        (7, set(), sympy.Integer(7)),
        (0.25, set(), sympy.Rational(1, 4)),
    ]
    for text, variables, expected in cases:
        assert sympy.simplify(parse_expression(text, variables, WHERE) - expected) == 0, text


def test_variables_are_only_the_given_ones():
    parse_expression("t", {"t"}, WHERE)
    with pytest.raises(AmgenInputError, match="unknown name 't'"):
        parse_expression("t", {"s"}, WHERE)


# --------------------------------------------------------------------------------------------
# Position and trajectory


def test_position_reference_is_constant_with_zero_velocity():
    ref = make_reference({"kind": "position", "xi_d": [2, 3, 2, "pi/4"]}, "x.toml: reference")
    assert isinstance(ref, PositionReference)
    for t in (0.0, 12.3):
        xi_d, v_d = ref.at(t, np.array([5.0, 1.0, 0.0, 0.0]))
        np.testing.assert_allclose(xi_d, [2, 3, 2, math.pi / 4])
        np.testing.assert_array_equal(v_d, np.zeros(4))
    xi_d[0] = 99.0
    assert ref.at(1.0, np.zeros(4))[0][0] == 2.0  # returns copies


def test_trajectory_velocity_is_the_derivative():
    ref = make_reference({"kind": "trajectory", "xi_d": PAPER_TRAJECTORY}, "x.toml: reference")
    assert isinstance(ref, TrajectoryReference)
    h = 1e-5
    for t in np.linspace(0.0, 150.0, 301):
        xi_d, v_d = ref.at(t, np.zeros(4))
        plus, minus = ref.at(t + h, np.zeros(4))[0], ref.at(t - h, np.zeros(4))[0]
        difference = (plus - minus) / (2 * h)
        difference[3] = wrap(plus[3] - minus[3]) / (2 * h)
        np.testing.assert_allclose(v_d, difference, atol=1e-6, rtol=0, err_msg=f"t = {t}")
    # the values themselves, and the heading is the direction of the trajectory's velocity
    xi_d, v_d = ref.at(2.0, np.zeros(4))
    np.testing.assert_allclose(
        xi_d[:3], [4 * math.sin(0.7) + 2, 8 * math.sin(0.35) - 1, 0.5 * math.sin(1.05) + 7]
    )
    assert xi_d[3] == pytest.approx(math.atan2(v_d[1], v_d[0]))


def test_trajectory_of_numbers_and_constants():
    ref = make_reference(
        {"kind": "trajectory", "xi_d": [1, "t", "t**2", "pi/2"]}, "x.toml: reference"
    )
    xi_d, v_d = ref.at(3.0, np.zeros(4))
    np.testing.assert_allclose(xi_d, [1, 3, 9, math.pi / 2])
    np.testing.assert_allclose(v_d, [0, 1, 6, 0])


def test_trajectory_that_cannot_be_evaluated():
    with pytest.raises(
        AmgenInputError, match=r"^x\.toml: reference\.xi_d: cannot be evaluated at t = 0"
    ):
        make_reference(
            {"kind": "trajectory", "xi_d": ["sqrt(t - 1)", 0, 0, 0]}, "x.toml: reference"
        )
    with pytest.raises(
        AmgenInputError, match=r"^x\.toml: reference\.xi_d\[0\]: .*unknown name 'dx'"
    ):
        make_reference(
            {"kind": "trajectory", "xi_d": ["dx", 0, 0, 0]}, "x.toml: reference"
        )  # only in xi_d[3]
    with pytest.raises(AmgenInputError, match=r"unknown name 's'"):
        make_reference({"kind": "trajectory", "xi_d": ["s", 0, 0, 0]}, "x.toml: reference")


# --------------------------------------------------------------------------------------------
# Paths


def path_point(ref, s):
    return ref._values(s)[0:3], ref._values(s)[3:6]


def test_path_defaults_and_first_closest_point_is_global():
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    assert isinstance(ref, PathReference)
    assert ref.scan == pytest.approx((0.0, math.pi / 6))  # one period
    assert ref.max_step == pytest.approx(5 * 1.5 * 0.1 / 74.2549, rel=1e-3)
    for s_true in np.linspace(0.0, math.pi / 6, 13)[1:-1]:
        p, _ = path_point(ref, s_true)
        ref.reset()
        xi_d, _ = ref.at(0.0, np.array([*p, 0.0]))
        assert ref.s == pytest.approx(s_true, abs=1e-9)
        np.testing.assert_allclose(xi_d[:3], p, atol=1e-9)


@pytest.mark.parametrize("offset", [0.3, -0.3, 1.0])
def test_closest_point_is_a_local_minimiser(offset):
    """A point offset along a normal from p(s) is closest to p(s): the same s comes back."""
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    rng = np.random.default_rng(1)
    for s_true in np.linspace(0.01, 0.5, 9):
        p, dp = path_point(ref, s_true)
        normal = np.cross(dp, rng.normal(size=3))
        normal /= np.linalg.norm(normal)
        x = p + offset * normal
        ref.reset(s_true + 0.5 * ref.max_step)
        xi_d, _ = ref.at(0.0, np.array([*x, 0.0]))
        assert ref.s == pytest.approx(s_true, abs=1e-9)
        np.testing.assert_allclose(xi_d[:3], p, atol=1e-8)
        d = np.linalg.norm(xi_d[:3] - x)
        for ds in (-1e-4, 1e-4, -1e-3, 1e-3):
            assert (
                np.linalg.norm(path_point(ref, ref.s + ds)[0] - x) >= d
            )  # a minimum, not a maximum


def test_path_velocity_is_tangent_with_the_desired_speed():
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    h = 1e-6
    for s_true in np.linspace(0.0, 0.5, 11):
        p, dp = path_point(ref, s_true)
        ref.reset(s_true)
        xi_d, v_d = ref.at(0.0, np.array([*p, 0.0]))
        v_p = v_d[:3]
        assert np.linalg.norm(v_p) == pytest.approx(1.5, rel=1e-12)
        np.testing.assert_allclose(np.cross(v_p, dp), 0, atol=1e-10)
        assert v_p @ dp > 0  # the direction of increasing s
        assert xi_d[3] == pytest.approx(math.atan2(dp[1], dp[0]))  # the heading of the tangent
        # xi_od_dot = d xi_od / ds * s_dot with s_dot = |v_p| / |p'|
        plus = ref._orient(s_true + h)[0]
        minus = ref._orient(s_true - h)[0]
        expected = wrap(plus - minus) / (2 * h) * 1.5 / np.linalg.norm(dp)
        assert v_d[3] == pytest.approx(expected, rel=1e-5, abs=1e-8)


def walk(ref, s_values, noise=0.0, seed=0):
    """Feed points p(s) (+ noise) to the reference; return the s it reports after each call."""
    rng = np.random.default_rng(seed)
    reported = []
    for s in s_values:
        p, _ = path_point(ref, s)
        ref.at(0.0, np.array([*(p + noise * rng.normal(size=3)), 0.0]))
        reported.append(ref.s)
    return np.array(reported)


def test_walking_along_the_path_moves_s_continuously():
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    speed, T0 = 1.5, 0.1
    s, walked = 0.0, []
    for _ in range(400):  # more than one lap, at the desired speed
        s += speed * T0 / np.linalg.norm(path_point(ref, s)[1])
        walked.append(s)
    reported = walk(ref, walked, noise=0.05)
    steps = np.abs(np.diff(reported))
    assert steps.max() <= ref.max_step * (1 + 1e-12)
    np.testing.assert_allclose(
        reported, walked, atol=5 * 0.05 / 74
    )  # 5 sigma of the noise along the path
    assert reported[-1] > math.pi / 6  # past one period: s keeps growing, no wrapping


def test_a_jump_moves_s_by_at_most_max_step():
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    p, _ = path_point(ref, 0.1)
    ref.at(0.0, np.array([*p, 0.0]))
    far, _ = path_point(ref, 0.2)
    previous = ref.s
    for _ in range(3):
        ref.at(0.0, np.array([*far, 0.0]))
        assert ref.s - previous == pytest.approx(ref.max_step, rel=1e-9)  # catches up step by step
        previous = ref.s
    for _ in range(20):
        ref.at(0.0, np.array([*far, 0.0]))
    assert ref.s == pytest.approx(0.2, abs=1e-9)


@pytest.mark.parametrize("branch", [0.0, math.pi])
def test_figure_eight_keeps_the_branch_at_the_crossing(branch):
    """x = 5 sin s, y = 5 sin s cos s crosses itself at the origin for s = 0 and s = pi."""
    ref = make_reference(FIGURE_EIGHT, "x.toml: reference")
    assert ref.scan == pytest.approx((0.0, 2 * math.pi))
    assert ref.max_step < 1.0  # far less than pi, the distance in s between the branches
    walked = branch + np.linspace(-0.8, 0.8, 81)  # through the crossing, exactly at it once
    assert np.any(np.isclose(walked, branch, atol=1e-12))
    reported = walk(ref, walked)
    laps = round((reported[0] - walked[0]) / (2 * math.pi))  # the first scan may find s + 2 pi k
    assert reported[0] - walked[0] == pytest.approx(2 * math.pi * laps, abs=1e-9)
    np.testing.assert_allclose(reported - 2 * math.pi * laps, walked, atol=1e-6)
    ref.reset()
    reported = walk(ref, walked, noise=0.05, seed=3) - 2 * math.pi * laps
    assert np.max(np.abs(reported - walked)) < 0.1  # never a jump to the other branch


def test_figure_eight_direction_at_the_crossing_follows_the_branch():
    ref = make_reference(FIGURE_EIGHT, "x.toml: reference")
    for branch in (0.0, math.pi):
        ref.reset()
        walk(ref, branch + np.linspace(-0.5, 0.0, 21))
        _, v_d = ref.at(0.0, np.array([0.0, 0.0, 2.0, 0.0]))
        _, dp = path_point(ref, branch)
        np.testing.assert_allclose(v_d[:3], 1.5 * dp / np.linalg.norm(dp), atol=1e-9)


def test_bracket_fallback_agrees_with_newton():
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    rng = np.random.default_rng(7)
    for s_true in rng.uniform(0, 0.5, 10):
        x = path_point(ref, s_true)[0] + 0.2 * rng.normal(size=3)
        lo, hi = s_true - ref.max_step, s_true + ref.max_step
        newton = ref._local(x, s_true, lo, hi)
        assert ref._bracket(x, s_true, lo, hi) == pytest.approx(newton, abs=1e-9)


def test_centre_of_a_circle_does_not_move_s():
    """Every point of the circle is closest to its centre: s must stay where it was."""
    ref = make_reference(
        {"kind": "path", "p": ["cos(s)", "sin(s)", 0], "orientation": "s", "speed": 1.0},
        "x.toml: reference",
    )
    ref.reset(1.0)
    xi_d, v_d = ref.at(0.0, np.zeros(4))
    assert ref.s == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(xi_d, [math.cos(1), math.sin(1), 0, 1.0])
    np.testing.assert_allclose(
        v_d, [-math.sin(1), math.cos(1), 0, 1.0]
    )  # xi_od = s: d/dt = s_dot = 1


def test_reset_forgets_the_state():
    ref = make_reference(PAPER_PATH, "x.toml: reference")
    assert ref.s is None
    p, _ = path_point(ref, 0.3)
    ref.at(0.0, np.array([*p, 0.0]))
    assert ref.s == pytest.approx(0.3)
    ref.reset()
    assert ref.s is None
    ref.reset(0.1)
    assert ref.s == 0.1


def test_non_periodic_path_needs_a_scan_window():
    spec = {"kind": "path", "p": ["s", "s**2", 0], "orientation": 0, "speed": 1.0}
    with pytest.raises(
        AmgenInputError, match=r"^x\.toml: reference\.scan: the path is not periodic"
    ):
        make_reference(spec, "x.toml: reference")
    ref = make_reference({**spec, "scan": [-2, 2], "s0": -2}, "x.toml: reference")
    xi_d, v_d = ref.at(0.0, np.array([1.0, 0.5, 0.0, 0.0]))
    d = 2 * (np.array([ref.s, ref.s**2]) - [1.0, 0.5]) @ [1.0, 2 * ref.s]
    assert abs(d) < 1e-9  # stationary: the closest point of the parabola
    assert np.linalg.norm(v_d[:3]) == pytest.approx(1.0)


BAD_SPECS = [
    ({"kind": "circle"}, "reference.kind", "unknown kind 'circle'"),
    ({"xi_d": [0, 0, 0, 0]}, "reference.kind", "missing required key"),
    ({"kind": "position", "xi_d": [0, 0, 0]}, "reference.xi_d", "list of 4 entries"),
    ({"kind": "position", "xi_d": [0, 0, 0, 0], "speed": 1}, "reference.speed", "unknown key"),
    (
        {"kind": "position", "xi_d": [0, 0, 0, "pi/zero"]},
        "reference.xi_d[3]",
        "unknown name 'zero'",
    ),
    ({"kind": "trajectory", "xi_d": ["t", "t", "t"]}, "reference.xi_d", "list of 4 entries"),
    (
        {"kind": "trajectory", "xi_d": ["t", "t", "__import__('os')", 0]},
        "reference.xi_d[2]",
        "not allowed",
    ),
    ({**PAPER_PATH, "speed": 0}, "reference.speed", "must be > 0"),
    ({**PAPER_PATH, "speed": float("inf")}, "reference.speed", "must be finite"),
    ({**PAPER_PATH, "max_step": -1}, "reference.max_step", "must be > 0"),
    ({**PAPER_PATH, "scan": [1, 0]}, "reference.scan", "s_min < s_max"),
    ({**PAPER_PATH, "p": ["s", "s"]}, "reference.p", "list of 3 entries"),
    ({**PAPER_PATH, "p": ["s", "t", "s"]}, "reference.p[1]", "unknown name 't'"),
    ({**PAPER_PATH, "p": [1, 2, 3]}, "reference.p", "does not depend on s"),
    ({**PAPER_PATH, "orientation": "atan2(dy)"}, "reference.orientation", "takes 2 arguments"),
    (
        {k: v for k, v in PAPER_PATH.items() if k != "speed"},
        "reference.speed",
        "missing required key",
    ),
]


@pytest.mark.parametrize("spec,key,phrase", BAD_SPECS, ids=[b[1] + ":" + b[2] for b in BAD_SPECS])
def test_bad_reference_tables(spec, key, phrase):
    with pytest.raises(AmgenInputError) as err:
        make_reference(spec, "x.toml: reference")
    message = str(err.value)
    assert message.startswith(f"x.toml: {key}: "), message
    assert phrase in message
