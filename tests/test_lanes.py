"""Several closed loops at once (issue #13): ``am_<sid>_simulate_lanes`` and c_runtime/am_lanes.h.

The lanes run the same control-step C as ``am_<sid>_simulate`` and the same plant operations,
with libm's sin, cos and sqrt lane by lane. So: every loop equals the scalar loop bit for bit, and
a loop does not depend on its lane or on its neighbours.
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
def test_lanes_are_the_scalar_loop_to_the_last_bit(name):
    """Every bundled scenario, realistic wind and noise, compensation on, current and off, 30 s:
    each lane against ``am_<sid>_simulate`` of the same loop, bit for bit (the same control step,
    the same plant operations in the same order, libm's sin, cos and sqrt lane by lane), and the
    same saturation masks."""
    lib, loops, steps = realistic_loops(name, seed=5)
    lanes = lib.run_lanes(loops, steps)
    for loop, got in zip(loops, lanes):
        log, true_xi, saturated = lib.run(*loop, steps)
        assert np.array_equal(got[0], log)
        assert np.array_equal(got[1], true_xi)
        assert np.array_equal(got[2], saturated)


def test_fast_angles_take_libm_in_their_lane_only():
    """Lanes whose angles move faster than 1/32 rad per RK4 stage take libm's values at the
    stage (the scalar plant's branch), lane by lane: a paper-trajectory loop started spinning
    (yaw and joint rates of 5 rad/s: increments up to 0.05 rad at h = 0.01 s) at a yaw of 64 pi
    (where libm at the rounded stage angle and the identities at the exact one differ in the
    last bits), beside unchanged loops, is the scalar loop's to the last bit, and so are they."""
    lib, loops, steps = realistic_loops("paper-trajectory", seed=9)
    config, plant, controller, (q0, mu0), sequences = loops[0]
    start = (
        np.array(q0) + [0, 0, 0, 64 * math.pi, 0, 0, 0],
        np.array(mu0) + [0, 0, 0, 5, 5, -5, 5],
    )
    mixed = [loops[1], (config, plant, controller, start, sequences), loops[2]]
    for loop, got in zip(mixed, lib.run_lanes(mixed, steps)):
        log, true_xi, _ = lib.run(*loop, steps)
        assert np.array_equal(got[0], log) and np.array_equal(got[1], true_xi)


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
