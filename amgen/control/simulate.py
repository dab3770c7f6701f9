"""Closed-loop simulation: reference -> kinematic controller -> dynamic compensation -> plant.

Discrete-time semantics, identical in both backends (the C backend runs the whole loop, reference
and plant included, in one call of the scenario's generated ``am_<sid>_simulate``; the Python
backend runs the generated Python modules and the scenario's generated Python reference, the same
operations in the same order; the disturbance sequences are drawn here once and passed in):

* control instants t_k = k T0; at t_k the controller reads q(k), mu(k) (plus sensor noise),
  computes mu_K(k) (eq. 63) and mu_D(k) (eq. 78, with the *controller's* model parameters), and
  the command sent, mu_ref(k) = saturate(mu_D or mu_K), is held constant on [t_k, t_k+1);
* the plant (eq. 49) integrates with classical RK4 at T0 / N;
* at k = 0: mu_K(-1) = mu_K(0), mu(-1) = mu(0); the plant starts from the scenario's q0, mu0.

The *realistic* setting (``Disturbances.realistic()``, seeded and documented there) adds wind,
sensor noise and a plant/controller model mismatch; the *ideal* one adds nothing and is
reproducible to the last bit in each backend.
"""

from __future__ import annotations

import copy
import ctypes
import hashlib
import importlib.util
import math
import re
import sys
from dataclasses import asdict, dataclass, field
from itertools import accumulate
from pathlib import Path

import numpy as np

from amgen import atomic, resources
from amgen.control.scenario import Scenario, load_scenario, scenario_id
from amgen.errors import AmgenInputError
from amgen.logs import write_csv
from amgen.model.description import RobotDescription, load_description
from amgen.model.hardware import sensor_noise
from amgen.model.parameter_file import load_delay, load_parameter_file
from amgen.model.parameters import resolve_parameters
from amgen.runtime import inputs, loader
from amgen.runtime.delay import DelayLine

COMPONENTS = ("wind", "noise", "mismatch")


@dataclass(frozen=True)
class Disturbances:
    """What the realistic setting adds. All zero/empty: the ideal setting.

    * wind: a velocity-equivalent disturbance delta on v_f, v_l, v_e (Remark 2: the velocity the
      vehicle would drift with if nothing compensated it), steady ``wind_steady`` (world frame,
      m/s) plus gusts, a first-order Gauss-Markov process per world axis with standard deviation
      ``gust_sigma`` and correlation time ``gust_tau``; rotated into the yaw frame each period.
      The realistic values (0.15 / -0.1 m/s steady, 0.1 m/s gusts horizontally, 0.04 m/s
      vertically) are the residual drift of a position-holding autopilot in a light breeze,
      a fraction of the 0.5 m/s that the saturated kinematic gains of Table 4 command;
    * noise: white Gaussian noise on the q and mu that the controller reads, with the standard
      deviations of :func:`amgen.model.hardware.sensor_noise`;
    * mismatch: the controller's model differs from the plant's: masses x1.15, inertias x0.8,
      Gd x1.2 and Gb x0.9 (the identified model of a real vehicle is rarely better).
    """

    wind_steady: tuple = (0.0, 0.0, 0.0)
    gust_sigma: tuple = (0.0, 0.0, 0.0)
    gust_tau: float = 3.0
    noise_q: tuple = ()
    noise_mu: tuple = ()
    mismatch: dict = field(default_factory=dict)
    seed: int = 1

    @classmethod
    def realistic(cls, n: int, components=COMPONENTS, seed: int = 1) -> Disturbances:
        noise_q, noise_mu = sensor_noise(n)
        return cls(
            wind_steady=(0.15, -0.1, 0.0) if "wind" in components else (0.0, 0.0, 0.0),
            gust_sigma=(0.1, 0.1, 0.04) if "wind" in components else (0.0, 0.0, 0.0),
            noise_q=noise_q if "noise" in components else (),
            noise_mu=noise_mu if "noise" in components else (),
            mismatch={"mass": 1.15, "inertia": 0.8, "Gd": 1.2, "Gb": 0.9}
            if "mismatch" in components
            else {},
            seed=seed,
        )

    @property
    def is_ideal(self) -> bool:
        return (
            not any(self.wind_steady)
            and not any(self.gust_sigma)
            and not self.noise_q
            and not self.mismatch
        )


def parse_disturbance(text: str | None, n: int, seed: int) -> Disturbances:
    """``none`` (default), ``realistic`` (all of them) or a comma list of wind, noise, mismatch."""
    if text in (None, "", "none"):
        return Disturbances()
    parts = COMPONENTS if text == "realistic" else tuple(p.strip() for p in text.split(","))
    unknown = [p for p in parts if p not in COMPONENTS]
    if unknown:
        raise AmgenInputError(
            f"--disturbance: unknown component {unknown[0]!r} (none, realistic, or a comma list of "
            f"{', '.join(COMPONENTS)})"
        )
    return Disturbances.realistic(n, parts, seed)


def parse_compensation(text: str) -> float:
    """on -> 0, off -> inf, switch:T -> T: compensation is active from this time on."""
    if text == "on":
        return 0.0
    if text == "off":
        return math.inf
    if text.startswith("switch:"):
        try:
            value = float(text[7:])
        except ValueError:
            value = math.nan
        if math.isfinite(value) and value >= 0:
            return value
    raise AmgenInputError(
        f"--compensation: {text!r} is not on, off or switch:T (T in seconds, >= 0)"
    )


def controller_parameters(desc: RobotDescription, plant: dict, mismatch: dict) -> dict:
    if not mismatch:
        return plant
    values = {k: (list(v) if isinstance(v, list) else v) for k, v in plant.items()}
    for name in desc.mass_parameters():
        values[name] *= mismatch["mass"]
    for name in desc.inertia_parameters():  # whole tensors scaled: they stay positive definite
        values[name] *= mismatch["inertia"]
    for gain in ("Gd", "Gb"):
        values[gain] = [v * mismatch[gain] for v in values[gain]]
    return resolve_parameters(desc, values)


# --------------------------------------------------------------------------------------------
# The two backends of the loop


class _StepLoop:
    """What the two step loops share: the plant and the controller's prediction over a dead time,
    both one ``plant_step`` of the backend's generated controls (``self.control``)."""

    def plant(self, q, mu, mu_ref, delta, duration=None, substeps=None):
        """(q, mu) after ``duration`` (default T0) of the plant under the held mu_ref."""
        duration, substeps = duration or self.s.T0, substeps or self.s.substeps
        return self.control.plant_step(self.plant_pp, mu_ref, delta, duration, substeps, q, mu)

    def predict(self, q, mu, mu_ref, duration, substeps):
        """(q, mu) after ``duration`` of the controller's model under the held mu_ref."""
        zero = np.zeros(len(q))
        return self.control.plant_step(self.ctrl_pp, mu_ref, zero, duration, substeps, q, mu)

    def task_pose(self, q):
        """The pose the controller computes (its own model, as am_<sid>_control_step)."""
        return self.task_pose_sc(q, self.trig(q))


class PythonLoop(_StepLoop):
    """Controllers and plant from the generated Python modules."""

    def __init__(self, desc, scenario: Scenario, plant: dict, controller: dict):
        model = loader.python_module(desc)
        self.control = loader.python_module(desc, "control")
        self.model, self.s = model, scenario
        self.plant_pp, self.ctrl_pp = model.prepare(plant), model.prepare(controller)
        self.state = self.control.CompensationState()

    def trig(self, q):
        """The sines and cosines at q that the controllers share (``angle_trig``)."""
        return self.control.angle_trig(q)

    def task_pose_sc(self, q, sc):
        return self.control.task_pose_sc(q, sc, self.ctrl_pp)

    def plant_pose(self, q):
        return self.model.task_pose(q, self.plant_pp)

    def kinematic(self, q, xi_d, v_d):
        s = self.s
        return self.control.kinematic_control(
            self.ctrl_pp, s.Gamma, s.sigma, s.K2, s.q_d, s.damping, q, xi_d, v_d
        )

    def kinematic_sc(self, q, sc, xi, xi_d, v_d):
        s = self.s
        return self.control.kinematic_control_sc(
            self.ctrl_pp, s.Gamma, s.sigma, s.K2, s.q_d, s.damping, q, sc, xi, xi_d, v_d
        )

    def compensation(self, q, mu, mu_K):
        s = self.s
        return self.control.dynamic_compensation(
            self.ctrl_pp, s.Omega, s.sigma_mu, s.T0, self.state, q, mu, mu_K, s.current_error
        )

    def compensation_sc(self, q, sc, mu, mu_K):
        s = self.s
        return self.control.dynamic_compensation_sc(
            self.ctrl_pp, s.Omega, s.sigma_mu, s.T0, self.state, q, sc, mu, mu_K, s.current_error
        )

    def saturate(self, command):
        return self.control.saturate(self.s.lower, self.s.upper, command)


class CLoop(_StepLoop):
    """Controllers and plant from the generated C (am_<robot>_control), function by function (the
    checks of the C controllers; ``simulate`` runs the scenario's whole generated loop instead)."""

    def __init__(self, desc, scenario: Scenario, plant: dict, controller: dict):
        self.s = scenario
        self.model, self.control = loader.CModel(desc), loader.CControl(desc)
        self.plant_pp, self.ctrl_pp = self.model.prepare(plant), self.model.prepare(controller)
        s = scenario
        self.kin_gains = self.control.struct(
            "KinematicGains", Gamma=s.Gamma, sigma=s.sigma, K2=s.K2, q_d=s.q_d, damping=s.damping
        )
        self.comp_gains = self.control.struct(
            "CompensationGains",
            Omega=s.Omega,
            sigma=s.sigma_mu,
            T0=s.T0,
            current_error=int(s.current_error),
        )
        self.state = self.control.struct("CompensationState")

    def trig(self, q):
        return self.control.angle_trig(q)

    def task_pose_sc(self, q, sc):
        return self.control.task_pose_sc(self.ctrl_pp, q, sc)

    def plant_pose(self, q):
        return self.model.call("task_pose", (q,), self.plant_pp)[0]

    def kinematic(self, q, xi_d, v_d):
        return self.control.kinematic_control(self.ctrl_pp, self.kin_gains, q, xi_d, v_d)

    def kinematic_sc(self, q, sc, xi, xi_d, v_d):
        return self.control.kinematic_control_sc(self.ctrl_pp, self.kin_gains, q, sc, xi, xi_d, v_d)

    def compensation(self, q, mu, mu_K):
        return self.control.dynamic_compensation(
            self.ctrl_pp, self.comp_gains, self.state, q, mu, mu_K
        )

    def compensation_sc(self, q, sc, mu, mu_K):
        return self.control.dynamic_compensation_sc(
            self.ctrl_pp, self.comp_gains, self.state, q, sc, mu, mu_K
        )

    def saturate(self, command):
        return self.control.saturate(self.s.lower, self.s.upper, command)


# --------------------------------------------------------------------------------------------
# The C backend: the scenario's generated loop (amgen.control.refcode), one call


def _rendered(kind: str, scenario: Scenario, desc: RobotDescription, render, *variant) -> Path:
    """The cached file that ``render()`` makes for this scenario and robot, found through the
    inputs index (:mod:`amgen.runtime.inputs`: no rendering, no SymPy) when rendered before."""
    key = inputs.digest(kind, repr(scenario), desc.path.read_bytes(), *variant)
    found = inputs.lookup(kind, key)
    if found is not None and Path(found).is_file():
        return Path(found)
    path = render()
    inputs.record(kind, key, str(path))
    return path


def _render_reference(scenario: Scenario, desc: RobotDescription) -> Path:
    from amgen.control.refcode import scenario_files

    sid = scenario_id(scenario)
    text = scenario_files(scenario, desc, backends=("python",))[f"python/am_{sid}_reference.py"]
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = resources.cache_dir() / "references" / f"am_{sid}_reference_{digest}.py"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic.write_text(path, text)
    return path


def reference_module(scenario: Scenario, desc: RobotDescription):
    """The scenario's generated Python reference (templates/python/reference.py.j2), rendered
    into the cache once and imported under its own name."""
    path = _rendered("reference-modules", scenario, desc, lambda: _render_reference(scenario, desc))
    if path.stem in sys.modules:
        return sys.modules[path.stem]
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[path.stem] = module
    return module


def _lane_count() -> int:
    """AM_LANES of c_runtime/am_lanes.h: how many loops ``am_<sid>_simulate_lanes`` runs at once
    (read from the header, so that a client that builds nothing knows it too)."""
    text = (resources.c_runtime() / "am_lanes.h").read_text(encoding="utf-8")
    return int(re.search(r"^#define AM_LANES (\d+)$", text, re.MULTILINE).group(1))


LANE_COUNT = _lane_count()


class CLoopLibrary:
    """The scenario's loop built for the host (``am_<sid>_loop``: model, controllers, reference,
    control step, plant) in double or float, with its structs' ctypes layouts (the robot's from
    the generated ``am_<robot>_ctypes.py``, the loop config's from the generated reference
    module: both rendered from the same context as the C headers)."""

    def __init__(self, scenario: Scenario, desc: RobotDescription, precision: str = "double"):
        if precision not in PRECISIONS:
            raise AmgenInputError(
                f"--precision: {precision!r} is not one of {', '.join(PRECISIONS)}"
            )
        self.scenario, self.desc, self.precision = scenario, desc, precision
        self.real = ctypes.c_float if precision == "float" else ctypes.c_double
        self.dtype = np.dtype("<f4") if precision == "float" else np.dtype("<f8")
        self.lib = ctypes.CDLL(str(_rendered("loops", scenario, desc, self._build, precision)))
        self.structs = loader.python_module(desc, "ctypes").structs(self.real)
        self.config_type = reference_module(scenario, desc).loop_structs(self.structs, self.real)[
            "Config"
        ]
        self.sid, self.rp = scenario_id(scenario), f"am_{desc.name}"

    def _build(self) -> Path:
        from amgen.control.firmware import host_library

        return host_library(self.scenario, self.desc, self.precision)

    def function(self, name: str):
        return getattr(self.lib, name)

    def pointer(self, array: np.ndarray):
        return array.ctypes.data_as(ctypes.POINTER(self.real))

    def params(self, values: dict):
        p = self.structs["Params"]()
        for name, value in values.items():
            setattr(
                p,
                name,
                (self.real * self.desc.n)(*value) if isinstance(value, (list, tuple)) else value,
            )
        return p

    def prepare(self, values: dict):
        """(params, prepared) structs: ``am_<robot>_prepare`` of this build."""
        p, pp = self.params(values), self.structs["Prepared"]()
        status = self.function(f"{self.rp}_prepare")(ctypes.byref(p), ctypes.byref(pp))
        if status != 0:
            raise AmgenInputError(f"{self.rp}_prepare: parameters rejected (status {status})")
        return p, pp

    def config(self, compensation: str, current_error: bool | None = None):
        """am_<sid>_config of the scenario, with the compensation setting (on, off, switch:T) and
        the reading of the error (default: the scenario's ``current_error``)."""
        s, switch_on = self.scenario, parse_compensation(compensation)
        if current_error is None:
            current_error = s.current_error
        config = self.config_type()
        kin, comp = config.kinematic, config.compensation
        kin.Gamma[:], kin.sigma[:], kin.K2[:], kin.q_d[:] = s.Gamma, s.sigma, s.K2, s.q_d
        kin.damping = s.damping
        comp.Omega[:], comp.sigma[:] = s.Omega, s.sigma_mu
        comp.T0, comp.current_error = s.T0, int(current_error)
        config.lower[:], config.upper[:] = s.lower, s.upper
        config.compensation_on = int(math.isfinite(switch_on))
        config.switch_on = switch_on if math.isfinite(switch_on) else 0.0
        return config

    def simulate(self, compensation, plant, model, wind, noise_q, noise_mu, steps):
        """``am_<sid>_simulate``: (log, true_xi, saturated instants per channel)."""
        s = self.scenario
        return self.run(
            self.config(compensation),
            self.prepare(plant)[1],
            self.prepare(model)[1],
            (s.q0, s.mu0),
            (wind, noise_q, noise_mu),
            steps,
        )

    def _loop_arrays(self, initial, sequences, steps):
        """The inputs (contiguous arrays of this precision, passed without a copy when they
        already are) and the zeroed outputs (log, true_xi, saturation masks) of one loop."""
        n, dtype = self.desc.n, self.dtype
        inputs = [np.ascontiguousarray(a, dtype) for a in (*initial, *sequences)]
        outputs = (
            np.zeros((steps, 1 + 4 * n + 8), dtype),
            np.zeros((steps, 4), dtype),
            np.zeros(steps, np.intc),
        )
        return inputs, outputs

    def _results(self, outputs):
        log, true_xi, masks = outputs
        return (
            log.astype(float, copy=False),
            true_xi.astype(float, copy=False),
            saturated_instants(masks, self.desc.n),
        )

    def run(self, config, plant_pp, ctrl_pp, initial, sequences, steps):
        """``am_<sid>_simulate`` from a config and prepared structs, the initial (q0, mu0) and
        the sequences (wind, noise_q, noise_mu): (log, true_xi, saturated instants per
        channel); RuntimeError if the loop stops (a non-finite state: the run diverged)."""
        inputs, outputs = self._loop_arrays(initial, sequences, steps)
        failed = ctypes.c_int(-1)
        status = self.function(f"am_{self.sid}_simulate")(
            ctypes.byref(plant_pp),
            ctypes.byref(ctrl_pp),
            ctypes.byref(config),
            ctypes.c_int(self.scenario.substeps),
            ctypes.c_int(steps),
            *(self.pointer(a) for a in inputs),
            self.pointer(outputs[0]),
            self.pointer(outputs[1]),
            outputs[2].ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
            ctypes.byref(failed),
        )
        if status != 0:
            raise RuntimeError(f"am_{self.sid}_simulate: status {status} at instant {failed.value}")
        return self._results(outputs)

    def run_lanes(self, loops, steps):
        """``am_<sid>_simulate_lanes``: up to ``LANE_COUNT`` loops at once, each ``(config,
        plant_pp, ctrl_pp, initial, sequences)`` as :meth:`run` takes them. The control steps
        are the same C; the plants advance side by side, the same operations with libm's sin,
        cos and sqrt lane by lane, so a loop's result is :meth:`run`'s to the last bit and depends
        on its own inputs only. Returns, per loop,
        :meth:`run`'s result or the RuntimeError of a loop that stopped."""
        if self.precision != "double":
            raise ValueError("run_lanes: the lanes are built in double precision only")
        if not 1 <= len(loops) <= LANE_COUNT:
            raise ValueError(f"run_lanes: 1 to {LANE_COUNT} loops, got {len(loops)}")
        count, real_p = len(loops), ctypes.POINTER(self.real)
        arrays = [self._loop_arrays(initial, sequences, steps) for *_, initial, sequences in loops]

        def pointers(kind, values):
            return (kind * count)(*values)

        structs = [
            pointers(ctypes.c_void_p, [ctypes.addressof(loop[j]) for loop in loops])
            for j in (1, 2, 0)  # plant, controller, config
        ]
        inputs = [pointers(real_p, [self.pointer(a[0][j]) for a in arrays]) for j in range(5)]
        outputs = [pointers(real_p, [self.pointer(a[1][j]) for a in arrays]) for j in (0, 1)]
        masks = pointers(
            ctypes.POINTER(ctypes.c_int),
            [a[1][2].ctypes.data_as(ctypes.POINTER(ctypes.c_int)) for a in arrays],
        )
        failed, status = (ctypes.c_int * count)(), (ctypes.c_int * count)()
        code = self.function(f"am_{self.sid}_simulate_lanes")(
            ctypes.c_int(count),
            *structs,
            ctypes.c_int(self.scenario.substeps),
            ctypes.c_int(steps),
            *inputs,
            *outputs,
            masks,
            failed,
            status,
        )
        if code != 0:
            raise RuntimeError(f"am_{self.sid}_simulate_lanes: status {code}")
        return [
            self._results(a[1])
            if status[j] == 0
            else RuntimeError(
                f"am_{self.sid}_simulate_lanes: loop {j}: status {status[j]} at instant {failed[j]}"
            )
            for j, a in enumerate(arrays)
        ]


def saturated_instants(masks, n: int) -> np.ndarray:
    """Per channel, the number of instants whose saturation mask (bit i: channel i) has it set."""
    masks = np.asarray(masks, dtype=np.int64)
    if not masks.any():  # the common case: nothing was clamped
        return np.zeros(n, dtype=np.int64)
    return ((masks[:, None] >> np.arange(n)) & 1).sum(axis=0)


PRECISIONS = ("double", "float")


# --------------------------------------------------------------------------------------------
# The run


@dataclass
class Run:
    scenario: Scenario
    backend: str
    compensation: str
    disturbances: Disturbances
    columns: list
    log: np.ndarray  # one row per control instant, in ``columns`` order
    true_xi: np.ndarray  # the end-effector pose of the plant (the log has what the controller read)
    xi_d: np.ndarray
    saturated: np.ndarray  # per channel: number of instants at which the command was clamped
    summary: dict = field(default_factory=dict)


def run_columns(n: int, m: int = 4) -> list[str]:
    names = ["t"]
    for prefix, size in (("q", n), ("mu", n), ("mu_K", n), ("mu_ref", n), ("xi", m), ("xi_d", m)):
        names += [f"{prefix}{i}" for i in range(size)]
    return names


def _sequences(dist: Disturbances, steps: int, n: int, T0: float):
    """Wind (world frame, per period) and sensor noise, drawn once from the seed."""
    rng = np.random.default_rng(dist.seed)
    a = math.exp(-T0 / dist.gust_tau)
    innovations = (
        math.sqrt(1 - a * a) * np.array(dist.gust_sigma) * rng.standard_normal((steps - 1, 3))
    )
    recursion = lambda g, x: a * g + x  # noqa: E731 (g(k) = a g(k-1) + innovation(k))
    gusts = np.array(  # the recursion in floats, axis by axis (Python floats: no numpy scalars)
        [list(accumulate(axis, recursion, initial=0.0)) for axis in innovations.T.tolist()]
    ).T
    wind = np.array(dist.wind_steady) + gusts
    noise_q = (
        rng.standard_normal((steps, n)) * np.array(dist.noise_q)
        if dist.noise_q
        else np.zeros((steps, n))
    )
    noise_mu = (
        rng.standard_normal((steps, n)) * np.array(dist.noise_mu)
        if dist.noise_mu
        else np.zeros((steps, n))
    )
    return wind, noise_q, noise_mu


DELAY_COMPENSATIONS = ("ignore", "predict")


def predict_over_delay(loop, line: DelayLine, q, mu, guess):
    """Delay compensation ``predict``: the state the controller's model reaches over the dead time
    H = max_c d_c from the measured (q, mu), driven by the commands already sent that are still
    in the plant's delay line (a copy of it: the controller knows what it sent), a Smith
    predictor on the state. Channel c's command of the instants from now on, which would act
    within H when d_c < H, is not known yet: the last command sent (``guess``) stands for it."""
    left = max(line.delays)
    ahead = copy.deepcopy(line)
    while left > 1e-12 * line.T0:
        for duration, substeps, command in ahead.pieces(guess):
            piece = min(duration, left)
            if piece <= 1e-12 * line.T0:
                break
            steps = max(1, int(round(substeps * piece / duration)))
            q, mu = loop.predict(q, mu, np.array(command), piece, steps)
            left -= piece
    return q, mu


def simulate(
    scenario: Scenario,
    desc: RobotDescription,
    backend: str = "python",
    compensation: str = "on",
    disturbances: Disturbances | None = None,
    params: dict | None = None,
    controller: dict | None = None,
    precision: str = "double",
    delay=None,
    delay_compensation: str = "ignore",
) -> Run:
    """``params``: the plant's parameters (default: the description's); ``controller``: the model
    the compensation uses (default: the plant's, or its mismatched copy in the realistic setting).

    ``backend="c"``: the whole loop in one call of the scenario's generated C
    (``am_<sid>_simulate``), in ``precision`` (``"float"``: what a microcontroller with a
    single-precision FPU runs); ``"python"``: the generated Python modules step by step (double),
    with the reference from the scenario's generated Python.

    ``delay``: the plant's input delay per channel (s; :mod:`amgen.runtime.delay`). With
    ``delay_compensation="ignore"`` the controller ignores it (the kinematic controller and the
    compensation, eq. 78, act on the measured state); ``"predict"``: on the state its model
    predicts over the dead time (:func:`predict_over_delay`). With a delay the C backend runs the
    generated C controllers and plant step by step (double), as the Python backend does, since
    the plant's delay line lives on the host.
    """
    if delay_compensation not in DELAY_COMPENSATIONS:
        raise AmgenInputError(
            f"--delay-compensation: {delay_compensation!r} is not one of "
            f"{', '.join(DELAY_COMPENSATIONS)}"
        )
    if precision not in PRECISIONS:
        raise AmgenInputError(f"--precision: {precision!r} is not one of {', '.join(PRECISIONS)}")
    if precision != "double" and backend != "c":
        raise AmgenInputError(
            "--precision float needs --backend c (the generated Python is double)"
        )
    dist = disturbances or Disturbances()
    switch_on = parse_compensation(compensation)
    plant = resolve_parameters(desc, params)
    model = (
        resolve_parameters(desc, controller)
        if controller
        else controller_parameters(desc, plant, dist.mismatch)
    )
    n, T0 = desc.n, scenario.T0
    steps = int(round(scenario.duration / T0)) + 1
    wind, noise_q, noise_mu = _sequences(dist, steps, n, T0)
    delayed = delay is not None and any(delay)
    if delayed and precision != "double":
        raise AmgenInputError("--precision float: a plant with an input delay runs in double only")
    line = DelayLine(delay if delay is not None else [0.0] * n, T0, scenario.substeps)
    stepped = backend != "c" or delayed  # the host's delay line needs the step-by-step loop
    if not stepped:
        log, true_xi, saturated = CLoopLibrary(scenario, desc, precision).simulate(
            compensation, plant, model, wind, noise_q, noise_mu, steps
        )
        xi_d = log[:, -4:].copy()
    else:
        loop = (CLoop if backend == "c" else PythonLoop)(desc, scenario, plant, model)
        predicting = delay_compensation == "predict" and delayed
        log, true_xi, xi_d, saturated = _step_loop(
            loop, scenario, desc, line, switch_on, predicting, (wind, noise_q, noise_mu)
        )
    run = Run(scenario, backend, compensation, dist, run_columns(n), log, true_xi, xi_d, saturated)
    run.summary = summarize(run, desc, plant, precision)
    if stepped:
        run.summary["settings"]["plant_delay"] = line.delays
        run.summary["settings"]["delay_compensation"] = delay_compensation
    return run


def _step_loop(loop, scenario, desc, line, switch_on, predicting, sequences):
    """The closed loop one control instant at a time (the controllers and the plant of ``loop``,
    the reference from the scenario's generated Python; the plant's delay line ``line``):
    (log rows, true poses, references, saturated instants per channel)."""
    wind, noise_q, noise_mu = sequences
    n, T0 = desc.n, scenario.T0
    steps = len(wind)
    ref = reference_module(scenario, desc)
    ref_state = ref.ReferenceState()
    q, mu = np.array(scenario.q0, float), np.array(scenario.mu0, float)
    rows, true_xi, xi_ds, masks = [], [], [], []
    winds = wind.tolist()  # floats: the wind rotation below is scalar arithmetic
    mu_ref = np.array(scenario.mu0, float)  # the prediction's guess before the first command
    for k in range(steps):
        t = k * T0
        q_read, mu_read = q + noise_q[k], mu + noise_mu[k]
        q_c, mu_c = q_read, mu_read  # the state the controllers act on
        if predicting:
            q_c, mu_c = predict_over_delay(loop, line, q_read, mu_read, mu_ref)
        # one set of sines and cosines per state, shared by its pose and both controllers
        sc = loop.trig(q_read)
        xi = xi_c = loop.task_pose_sc(q_read, sc)
        if q_c is not q_read:
            sc = loop.trig(q_c)
            xi_c = loop.task_pose_sc(q_c, sc)
        xi_d, v_d = (np.array(v, float) for v in ref.reference(ref_state, t, list(xi_c)))
        mu_K, _ = loop.kinematic_sc(q_c, sc, xi_c, xi_d, v_d)
        mu_D = loop.compensation_sc(q_c, sc, mu_c, mu_K)  # always: keeps mu_K(k-1), mu(k-1)
        mu_ref, mask = loop.saturate(mu_D if t >= switch_on else mu_K)
        masks.append(mask)
        rows.append(np.concatenate([[t], q_read, mu_read, mu_K, mu_ref, xi, xi_d]))
        true_xi.append(loop.plant_pose(q))
        xi_ds.append(xi_d)
        if k + 1 < steps:
            c, s = math.cos(q[3]), math.sin(q[3])
            w = winds[k]
            delta = [c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2]] + [0.0] * (n - 3)
            for duration, substeps, command in line.pieces(mu_ref):
                q, mu = loop.plant(q, mu, np.array(command), delta, duration, substeps)
    return np.array(rows), np.array(true_xi), np.array(xi_ds), saturated_instants(masks, n)


def _orientation_error(xi_d, xi):
    e = xi_d - xi
    return e - 2 * np.pi * np.ceil((e - np.pi) / (2 * np.pi))


def summarize(run: Run, desc: RobotDescription, plant: dict, precision: str = "double") -> dict:
    """Errors of the plant's true end-effector pose against the reference."""
    position = np.linalg.norm(run.xi_d[:, :3] - run.true_xi[:, :3], axis=1)
    orientation = _orientation_error(run.xi_d[:, 3], run.true_xi[:, 3])
    n = desc.n
    q_final = run.log[-1, 1 : 1 + n]
    s = run.scenario
    phases = {}
    switch = parse_compensation(run.compensation)
    if (
        0 < switch < s.duration
    ):  # the paper's trajectory experiment: RMSE before and after switching on
        after = run.log[:, 0] >= switch
        phases = {
            "rmse_position_before_switch": float(np.sqrt(np.mean(position[~after] ** 2))),
            "rmse_position_after_switch": float(np.sqrt(np.mean(position[after] ** 2))),
        }
    return {
        "scenario": s.name,
        "robot": desc.name,
        "backend": run.backend,
        "precision": precision,
        "setting": "ideal" if run.disturbances.is_ideal else "realistic",
        "compensation": run.compensation,
        "rmse_position": float(np.sqrt(np.mean(position**2))),
        "rmse_orientation": float(np.sqrt(np.mean(orientation**2))),
        "rmse_position_second_half": float(np.sqrt(np.mean(position[len(position) // 2 :] ** 2))),
        "final_position_error": float(position[-1]),
        **phases,
        "final_orientation_error": float(abs(orientation[-1])),
        "joint_errors": [float(v) for v in np.array(s.q_d) - q_final[4:]],
        "max_final_joint_error": float(np.max(np.abs(np.array(s.q_d) - q_final[4:]))),
        "saturated_instants": {desc.velocities[i]: int(v) for i, v in enumerate(run.saturated)},
        "settings": {
            "T0": s.T0,
            "substeps": s.substeps,
            "duration": s.duration,
            "instants": len(run.log),
            "disturbances": asdict(run.disturbances),
            "plant_parameters": plant,
            "metrics_from": "the plant's true end-effector pose (log.csv holds what the "
            "controller read)",
        },
    }


def write_outputs(run: Run, out: Path) -> None:
    """DIR/log.csv and DIR/summary.json (each written to a temporary name, then renamed)."""
    with atomic.locked(out):  # a concurrent command on the same DIR: pairs stay consistent
        write_csv(out / "log.csv", run.columns, run.log)
        atomic.write_json(out / "summary.json", run.summary)


def run_scenario(
    name: str,
    robot: str | None,
    backend: str,
    compensation: str,
    disturbance: str | None,
    seed: int = 1,
    params: str | None = None,
    precision: str = "double",
    delay_compensation: str = "ignore",
) -> Run:
    """A scenario (bundled name or file) on its own robot, or on ``robot`` of the same size;
    ``params``: a parameter file (e.g. from ``amgen identify``) for the plant (and controller);
    its input delay (``[model] delay``), if any, acts on the plant; the controller ignores it or
    predicts over it (``delay_compensation``, :func:`simulate`)."""
    desc = load_description(robot) if robot else None
    scenario = load_scenario(name, desc.n if desc else None)
    desc = desc or load_description(scenario.robot)
    values = load_parameter_file(params, desc) if params else None
    delay = load_delay(params, desc) if params else None
    disturbances = parse_disturbance(disturbance, desc.n, seed)
    return simulate(
        scenario,
        desc,
        backend,
        compensation,
        disturbances,
        values,
        precision=precision,
        delay=delay,
        delay_compensation=delay_compensation,
    )


def default_output(run: Run) -> Path:
    return Path("out") / "simulate" / f"{run.scenario.name}-{run.backend}"


def summary_line(run: Run) -> str:
    s = run.summary
    return (
        f"{s['scenario']} ({s['backend']}, {s['precision']}, {s['setting']}, compensation "
        f"{s['compensation']}): "
        f"RMSE position {s['rmse_position']:.4f} m, final position error "
        f"{s['final_position_error']:.2e} m, max final joint error "
        f"{s['max_final_joint_error']:.2e} rad"
    )
