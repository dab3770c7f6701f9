"""Loading a robot's generated code: the generated Python modules and the compiled C.

A bundled robot's code is the committed ``generated/`` tree; any other description is derived
and rendered into the cache once, and found again by a digest of its inputs
(:mod:`amgen.runtime.inputs`: the description and amgen's sources) without deriving it in a later
process. This is the only place the derivation is imported.
The C structs are never restated here: their ctypes layouts come from the generated
``am_<robot>_ctypes.py`` (rendered from the same description as the headers), and the shapes of
every function's outputs from the manifest.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import sys
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from amgen import resources
from amgen.codegen.manifest import FUNCTIONS, shape_of
from amgen.model.description import GAIN_NAMES, RobotDescription
from amgen.runtime import build, inputs

_TREES: dict[RobotDescription, Path] = {}  # trees found or derived in this process
# the processes that derive and CSE a robot of the user's, as `amgen generate --robot` does
# (icub_arm's `amgen verify`, builds cached: 132.6 s with one, 73.2 s with two; 2026-12-25)
WORKERS = 2
PRECISIONS = ("double", "float")


def _is_bundled(desc: RobotDescription) -> bool:
    return (
        desc.path.resolve().parent == resources.robots()
        and (resources.generated() / "c" / f"am_{desc.name}.c").is_file()
    )


def generated_tree(desc: RobotDescription) -> Path:
    """The generated tree holding this robot: ``generated/`` for a bundled robot, else a tree in
    the cache: the one recorded for the same inputs (the description and amgen's sources) if it
    is still there, else derived and rendered now (a 7-joint arm: 20-40 s)."""
    if _is_bundled(desc):
        return resources.generated()
    if desc in _TREES and _TREES[desc].is_dir():
        return _TREES[desc]
    key = inputs.digest("robot tree", repr(desc))
    known = inputs.lookup("trees", key)
    if known is None or not Path(known).is_dir():
        from amgen.codegen.emit import render_tree, write_tree

        files = render_tree([derived_model(desc)], WORKERS)
        digest = hashlib.sha256("".join(k + v for k, v in files.items()).encode()).hexdigest()
        tree = resources.cache_dir() / "trees" / f"{desc.name}-{digest[:16]}"
        if not tree.is_dir():
            write_tree(files, tree)
        inputs.record("trees", key, str(tree))
        known = str(tree)
    _TREES[desc] = Path(known)
    return _TREES[desc]


@lru_cache(maxsize=1)
def derived_model(desc: RobotDescription):
    """``derive_model(desc)`` in :data:`WORKERS` processes, kept for the next call in this process
    (``amgen verify``'s tree and its SymPy reference share it; one at a time, so that a process
    going through many robots does not keep every model)."""
    from amgen.derive import derive_model

    return derive_model(desc, WORKERS)


def python_module(desc: RobotDescription, part: str = ""):
    """The generated module ``am_<robot>`` (``part``: ``""``, ``"control"`` or ``"ctypes"``),
    imported under its own name so that the generated modules can import each other."""
    name = f"am_{desc.name}" + (f"_{part}" if part else "")
    path = generated_tree(desc) / "python" / f"{name}.py"
    loaded = sys.modules.get(name)
    if loaded is not None and getattr(loaded, "__file__", None) == str(path):
        return loaded
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


class CLibrary:
    """One compiled library of a robot's generated C, in double or float."""

    target = ""  # the CMake target after the robot's prefix: "" (model), "_control"

    def __init__(self, desc: RobotDescription, precision: str = "double"):
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, not {precision!r}")
        self.desc, self.precision, self.n = desc, precision, desc.n
        self.real = ctypes.c_float if precision == "float" else ctypes.c_double
        self.dtype = np.float32 if precision == "float" else np.float64
        self.prefix = f"am_{desc.name}"
        self.structs = python_module(desc, "ctypes").structs(self.real)

    @cached_property
    def library(self) -> ctypes.CDLL:
        directory = build.build(generated_tree(self.desc), self.precision)
        return ctypes.CDLL(str(build.shared_library(directory, self.prefix + self.target)))

    def function(self, name: str):
        return getattr(self.library, f"{self.prefix}_{name}")

    def array(self, values) -> np.ndarray:
        return np.ascontiguousarray(values, dtype=self.dtype)

    def pointer(self, array: np.ndarray):
        return array.ctypes.data_as(ctypes.POINTER(self.real))


class CModel(CLibrary):
    """``am_<robot>``: prepare and every function of the manifest."""

    def params(self, values: dict):
        p = self.structs["Params"]()
        for name, value in values.items():
            vector = (self.real * self.n)(*value) if name in GAIN_NAMES else value
            setattr(p, name, vector)
        return p

    def prepare(self, values: dict):
        """The prepared struct for these parameter values (``am_<robot>_prepare``)."""
        pp = self.structs["Prepared"]()
        status = self.function("prepare")(ctypes.byref(self.params(values)), ctypes.byref(pp))
        if status != 0:
            raise ValueError(f"{self.prefix}_prepare returned status {status}")
        return pp

    def call(self, name: str, inputs, pp) -> list[np.ndarray]:
        """The outputs of the manifest's function ``name`` at these input arrays."""
        spec = next(f for f in FUNCTIONS if f.name == name)
        arrays = [self.array(x) for x in inputs]
        outs = [np.zeros(shape_of(o, self.n), dtype=self.dtype) for o in spec.outputs]
        args = [self.pointer(a) for a in arrays] + [ctypes.byref(pp)]
        self.function(name)(*args, *[self.pointer(o) for o in outs])
        return [o.astype(float) for o in outs]


class CControl(CLibrary):
    """``am_<robot>_control``: the controllers (eqs. 63, 78), saturation and the plant (eq. 49)."""

    target = "_control"

    def struct(self, name: str, **fields):
        """A controller struct (``KinematicGains``, ...) with these field values."""
        cls = self.structs[name]
        value = cls()
        for field, ftype in cls._fields_:
            if field in fields:
                v = fields[field]
                setattr(value, field, ftype(*v) if hasattr(ftype, "_length_") else v)
        return value

    def _status(self, status: int, what: str) -> None:
        if status != 0:
            raise RuntimeError(f"{self.prefix}_{what} returned status {status}")

    def angle_trig(self, q) -> np.ndarray:
        """sc at q (``angle_trig``), in the library's precision, as a control step keeps it."""
        q, sc = self.array(q), np.zeros(2 * self.n, self.dtype)
        self.function("angle_trig")(self.pointer(q), self.pointer(sc))
        return sc

    def task_pose_sc(self, pp, q, sc):
        """The controllers' pose at q from sc = ``angle_trig(q)``, as a control step computes it."""
        q, sc, xi = self.array(q), self.array(sc), np.zeros(4, self.dtype)
        self.function("task_pose_sc")(
            self.pointer(q), self.pointer(sc), ctypes.byref(pp), self.pointer(xi)
        )
        return xi.astype(float)

    def kinematic_control(self, pp, gains, q, xi_d, v_d):
        """(mu_K, mu_h) of eq. 63."""
        return self._kinematic("kinematic_control", pp, gains, q, xi_d, v_d)

    def kinematic_control_sc(self, pp, gains, q, sc, xi, xi_d, v_d):
        """(mu_K, mu_h) of eq. 63 with sc = ``angle_trig(q)`` and the pose xi given."""
        return self._kinematic("kinematic_control_sc", pp, gains, q, sc, xi, xi_d, v_d)

    def _kinematic(self, name: str, pp, gains, *vectors):
        arrays = [self.array(v) for v in vectors]  # alive while C reads them
        mu_K, mu_h = np.zeros(self.n, self.dtype), np.zeros(self.n, self.dtype)
        pointers = [self.pointer(a) for a in (*arrays, mu_K, mu_h)]
        self._status(self.function(name)(ctypes.byref(pp), ctypes.byref(gains), *pointers), name)
        return mu_K.astype(float), mu_h.astype(float)

    def dynamic_compensation(self, pp, gains, state, q, mu, mu_K):
        """mu_D of eq. 78; updates ``state``."""
        return self._compensation("dynamic_compensation", pp, gains, state, q, mu, mu_K)

    def dynamic_compensation_sc(self, pp, gains, state, q, sc, mu, mu_K):
        """mu_D of eq. 78 with sc = ``angle_trig(q)`` given; updates ``state``."""
        return self._compensation("dynamic_compensation_sc", pp, gains, state, q, sc, mu, mu_K)

    def _compensation(self, name: str, pp, gains, state, *vectors):
        arrays = [self.array(v) for v in vectors]
        mu_D = np.zeros(self.n, self.dtype)
        pointers = [self.pointer(a) for a in (*arrays, mu_D)]
        status = self.function(name)(
            ctypes.byref(pp), ctypes.byref(gains), ctypes.byref(state), *pointers
        )
        self._status(status, name)
        return mu_D.astype(float)

    def saturate(self, lower, upper, command):
        """(clamped command, bit mask of the clamped channels)."""
        lower, upper, command = (self.array(v) for v in (lower, upper, command))
        out = np.zeros(self.n, self.dtype)
        mask = self.function("saturate")(
            self.pointer(lower), self.pointer(upper), self.pointer(command), self.pointer(out)
        )
        if mask < 0:
            raise RuntimeError(f"{self.prefix}_saturate: non-finite command")
        return out.astype(float), mask

    def plant_step(self, pp, mu_ref, delta, T0: float, substeps: int, q, mu):
        """(q, mu) after one period T0 of eq. 49 under the held command mu_ref."""
        q, mu, mu_ref, delta = (self.array(v).copy() for v in (q, mu, mu_ref, delta))
        self._status(
            self.function("plant_step")(
                ctypes.byref(pp),
                self.pointer(mu_ref),
                self.pointer(delta),
                self.real(T0),
                ctypes.c_int(substeps),
                self.pointer(q),
                self.pointer(mu),
            ),
            "plant_step",
        )
        return q.astype(float), mu.astype(float)


class CPlant:
    """The generated C plant alone (eq. 49 by RK4 under a zero-order hold), e.g. for excitation."""

    def __init__(self, desc: RobotDescription, values: dict, T0: float, substeps: int = 10):
        self.control = CControl(desc)
        self.pp = CModel(desc).prepare(values)
        self.T0, self.substeps = T0, substeps

    def step(self, q, mu, mu_ref, delta=None):
        delta = np.zeros(len(q)) if delta is None else delta
        return self.control.plant_step(self.pp, mu_ref, delta, self.T0, self.substeps, q, mu)
