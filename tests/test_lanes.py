"""Several closed loops at once (issue #13): ``am_<sid>_simulate_lanes`` and c_runtime/am_lanes.h.

The lanes run the same control-step C as ``am_<sid>_simulate`` and the same plant expressions;
only sin and cos differ (am_lanes.h's polynomials, not libm). So: the trigonometry is checked
against libm in ulps, the loops against the scalar loop to a tolerance that those ulps explain,
and a loop's independence of its lane and of its neighbours bit for bit.
"""

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest

from amgen import resources
from amgen.control.scenario import bundled_scenarios, load_scenario
from amgen.control.simulate import LANE_COUNT, CLoopLibrary, Disturbances, _sequences
from amgen.model.description import bundled_robots, load_description
from amgen.model.parameters import resolve_parameters

FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion"]
TRIG_DRIVER = r"""
#include "am_lanes.h"
void lanes_trig(long n, const double *x, double *s, double *c)
{
    long i;
    int l;
    for (i = 0; i + AM_LANES <= n; i += AM_LANES) {
        am_lanes v, a, b;
        for (l = 0; l < AM_LANES; ++l) {
            v[l] = x[i + l];
        }
        a = am_lanes_sin(v);
        b = am_lanes_cos(v);
        for (l = 0; l < AM_LANES; ++l) {
            s[i + l] = a[l];
            c[i + l] = b[l];
        }
    }
}
"""


@pytest.fixture(scope="module")
def lanes_trig(tmp_path_factory):
    """am_lanes_sin / am_lanes_cos on an array (a driver built here with gcc, -Werror)."""
    if shutil.which("gcc") is None:
        pytest.fail("gcc is not installed (.ci/run installs it)")
    directory = tmp_path_factory.mktemp("lanes")
    (directory / "driver.c").write_text(TRIG_DRIVER)
    library = directory / "libdriver.so"
    result = subprocess.run(
        ["gcc", *FLAGS, "-Werror", "-fPIC", "-shared", f"-I{resources.c_runtime()}"]
        + [str(directory / "driver.c"), "-o", str(library), "-lm"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    lib = ctypes.CDLL(str(library))

    def evaluate(x):
        x = np.ascontiguousarray(x, float)
        assert len(x) % 4 == 0
        s, c = np.empty_like(x), np.empty_like(x)
        pointer = ctypes.POINTER(ctypes.c_double)
        lib.lanes_trig(ctypes.c_long(len(x)), *(a.ctypes.data_as(pointer) for a in (x, s, c)))
        return s, c

    return evaluate


def ulps(got: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """|got - exact| in units of the last place of exact (of the smallest normal near zero)."""
    spacing = np.spacing(np.maximum(np.abs(exact), np.finfo(float).tiny))
    return np.abs(got - exact) / spacing


def test_lane_sin_and_cos_are_within_about_an_ulp_of_libm(lanes_trig):
    """Over the angles a plant reaches (|x| <= 100) and far beyond (up to the reduction limit),
    against math.sin / math.cos (the C library's, which the scalar loop calls). The kernels are
    fdlibm's (< 1 ulp from the exact value), libm's are within 1 ulp too: 2 ulps between the two.
    Near a zero of sin or cos the reduction's absolute error (~1e-16 |x| / 2^52 at most) counts
    against a tiny value, so there the difference is checked in absolute terms."""
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            rng.uniform(-4, 4, 40000),
            rng.uniform(-100, 100, 40000),
            rng.uniform(-8e5, 8e5, 20000),
            np.arange(-64, 64) * (math.pi / 4),  # the quadrant boundaries and their neighbours
            np.nextafter(np.arange(-64, 64) * (math.pi / 4), np.inf),
            [0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e-8, math.pi, -math.pi],
        ]
    )
    x = x[: len(x) // 4 * 4]
    s, c = lanes_trig(x)
    exact_s, exact_c = np.array([math.sin(v) for v in x]), np.array([math.cos(v) for v in x])
    for got, exact in ((s, exact_s), (c, exact_c)):
        away = np.abs(exact) > 1e-3
        assert np.max(ulps(got[away], exact[away])) <= 2
        assert np.max(np.abs(got - exact) / np.maximum(1.0, np.abs(x))) <= 4e-16
    assert np.signbit(s[x == 0]).tolist() == np.signbit(x[x == 0]).tolist()  # sin(-0) = -0


def test_lanes_outside_the_reduction_limit_or_not_finite_get_libm(lanes_trig):
    """Per lane: a lane beyond AM_LANES_TRIG_LIMIT, infinite or NaN gets libm's value, bit for
    bit, whatever its neighbours are."""
    x = np.array([1.0, 823550.0, math.inf, 2.0, math.nan, -1e300, 3.0, -math.inf])
    s, c = lanes_trig(x)
    for i in (1, 5):
        assert s[i] == math.sin(x[i]) and c[i] == math.cos(x[i])
    assert np.all(np.isnan(s[[2, 4, 7]])) and np.all(np.isnan(c[[2, 4, 7]]))
    inside = lanes_trig(np.array([1.0, 0.5, 0.25, 2.0, 0.5, 0.5, 3.0, 0.5]))
    for i in (0, 3, 6):
        assert s[i] == inside[0][i] and c[i] == inside[1][i]


def realistic_loops(name: str, seed: int, variants=("on", "current", "off")):
    """The loops of one realistic run of scenario ``name``: its plant (the description's
    parameters), the scenario's controller, seeded wind and noise, one loop per variant."""
    scenario = load_scenario(name)
    desc = load_description(scenario.robot)
    lib = CLoopLibrary(scenario, desc)
    steps = int(round(min(scenario.duration, 30.0) / scenario.T0)) + 1
    dist = Disturbances.realistic(desc.n, seed=seed)
    sequences = [np.ascontiguousarray(a) for a in _sequences(dist, steps, desc.n, scenario.T0)]
    plant = lib.prepare(resolve_parameters(desc, None))[1]
    initial = (scenario.q0, scenario.mu0)
    configs = [lib.config("on" if v == "current" else v, v == "current") for v in variants]
    loops = [(config, plant, plant, initial, sequences) for config in configs]
    return lib, loops, steps


SCENARIOS = [name for name, _ in bundled_scenarios()]


@pytest.mark.parametrize("name", SCENARIOS)
def test_lanes_agree_with_the_scalar_loop(name):
    """Every bundled scenario, realistic wind and noise, compensation on, current and off, 30 s:
    each lane against ``am_<sid>_simulate`` of the same loop. Only sin and cos of the plant
    differ (<= 2 ulps, above); the closed loop does not amplify them much: 1e-13 measured on
    the paper trajectory's log, whose entries reach ~10. The tolerance, 1e-9 absolute, keeps a
    4-digit margin; a wrong expression, RK4 stage or log column shows up at 1e-3 or more. The
    saturation masks are equal."""
    lib, loops, steps = realistic_loops(name, seed=5)
    lanes = lib.run_lanes(loops, steps)
    for loop, got in zip(loops, lanes):
        log, true_xi, saturated = lib.run(*loop, steps)
        assert np.max(np.abs(got[0] - log)) <= 1e-9
        assert np.max(np.abs(got[1] - true_xi)) <= 1e-9
        assert np.array_equal(got[2], saturated)


def test_a_loop_does_not_depend_on_its_lane_or_its_neighbours():
    """The same loop alone, in lane 0 among three, and in lane 3 behind other loops: the same
    log, bit for bit (every operation is lane-wise)."""
    lib, loops, steps = realistic_loops("paper-trajectory", seed=7)
    _, others, _ = realistic_loops("paper-trajectory", seed=8)
    alone = lib.run_lanes(loops[:1], steps)[0]
    first = lib.run_lanes(loops, steps)[0]
    last = lib.run_lanes([others[0], others[2], loops[1], loops[0]], steps)[3]
    for a, b in ((alone, first), (alone, last)):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert np.array_equal(a[2], b[2])


def test_a_loop_that_stops_stops_alone_at_the_scalar_loops_instant():
    """A NaN reading at instant 40 (the control step rejects it) and an infinite wind at instant
    25 (the plant step rejects it): those two loops report the scalar loop's status and instant;
    the loop beside them runs to the end as it does alone."""
    lib, loops, steps = realistic_loops("paper-trajectory", seed=9, variants=("on",) * 3)
    wind, noise_q, noise_mu = (a.copy() for a in loops[0][4])
    noise_q[40, 2] = math.nan
    bad_wind = wind.copy()
    bad_wind[25, 0] = math.inf
    reading = (*loops[0][:4], (wind, noise_q, noise_mu))
    world = (*loops[0][:4], (bad_wind, *loops[0][4][1:]))
    results = lib.run_lanes([reading, loops[1], world], steps)
    for loop, result in ((reading, results[0]), (world, results[2])):
        with pytest.raises(RuntimeError) as scalar:
            lib.run(*loop, steps)
        assert isinstance(result, RuntimeError)
        assert str(result).split(": ", 2)[2] == str(scalar.value).split(": ", 1)[1]
    assert "at instant 40" in str(results[0]) and "at instant 25" in str(results[2])
    alone = lib.run_lanes(loops[1:2], steps)[0]
    assert np.array_equal(results[1][0], alone[0])


def test_lane_count_and_bad_arguments():
    lib, loops, steps = realistic_loops("paper-trajectory", seed=1, variants=("on",))
    built = ctypes.c_int.in_dll(lib.lib, f"am_{lib.sid}_lane_count").value
    assert built == LANE_COUNT == 4  # the built library's AM_LANES, and the header's
    for count in (0, 5):
        with pytest.raises(ValueError, match="1 to 4 loops"):
            lib.run_lanes(loops * count, steps)
    simulate_lanes = lib.function(f"am_{lib.sid}_simulate_lanes")
    nothing = [None] * 13
    assert simulate_lanes(ctypes.c_int(1), *nothing[:3], 10, 10, *nothing[3:]) == 4


ROBOT_NAMES = [load_description(b).name for b in bundled_robots()]
USE_LANES = """
#include "am_ROBOT_lanes.h"
int step(const am_ROBOT_prepared *pp, am_lanes q[AM_UPPER_NQ], am_lanes mu[AM_UPPER_NQ],
    const am_lanes command[AM_UPPER_NQ])
{
    am_ROBOT_prepared_lanes lanes;
    int l;
    for (l = 0; l < AM_LANES; ++l) {
        am_ROBOT_prepared_lanes_set(&lanes, l, pp);
    }
    return (int)am_ROBOT_plant_step_lanes(&lanes, command, am_lanes_broadcast(0.01), 10, q, mu)[0];
}
"""


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_every_robots_lanes_header_compiles_without_warnings(tmp_path, compiler, name):
    """generated/c/am_<robot>_lanes.h of every bundled robot (also those without a scenario,
    whose loops nothing else builds), used as the scenario loop uses it, warning-free."""
    if shutil.which(compiler) is None:
        pytest.fail(f"{compiler} is not installed (.ci/run installs it)")
    source = tmp_path / "use.c"
    source.write_text(USE_LANES.replace("ROBOT", name).replace("UPPER", name.upper()))
    result = subprocess.run(
        [compiler, *FLAGS, "-Wshadow", "-Werror", f"-I{resources.generated() / 'c'}"]
        + [f"-I{resources.c_runtime()}", "-c", str(source), "-o", str(tmp_path / "use.o")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr


def test_lanes_are_double_only():
    """A float build has no lanes (am_lanes.h is double only): a clear error, not a missing
    symbol."""
    scenario = load_scenario("paper-trajectory")
    lib = CLoopLibrary(scenario, load_description(scenario.robot), "float")
    with pytest.raises(ValueError, match="double precision only"):
        lib.run_lanes([], 10)
