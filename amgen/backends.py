"""Five ways to evaluate a robot's model, behind one interface, for ``eval`` and ``verify``.

* ``sympy``: the derived expressions through ``sympy.lambdify`` (the derivation itself);
* ``python``: the generated numpy module;
* ``c``: the generated C99, built with CMake and loaded with ctypes (double or float);
* ``cpp``: the generated header-only C++/Eigen code through a small C ABI (tests/native);
* ``casadi``: an independent derivation with CasADi (``amgen.casadi_model``).

``evaluate(q, mu)`` returns every quantity of :data:`OUTPUTS`, with Cbar evaluated at
``q_dot = T(q) mu`` and C at ``mu`` (the ``amgen eval`` contract), plus the fused outputs.
"""

from __future__ import annotations

import ctypes
from functools import cached_property

import numpy as np

from . import build
from .description import GAIN_NAMES, RobotDescription
from .parameters import parameter_vector

BACKENDS = ("sympy", "python", "c", "cpp", "casadi")

# (name, shape as a function of (n, m)); order shared with tests/native/eigen_binding.cpp.
OUTPUTS = (
    ("xi", lambda n, m: (m,)), ("J", lambda n, m: (m, n)), ("T", lambda n, m: (n, n)),
    ("T_dot", lambda n, m: (n, n)), ("q_dot", lambda n, m: (n,)), ("Mbar", lambda n, m: (n, n)),
    ("Cbar", lambda n, m: (n, n)), ("Cbar_qdot", lambda n, m: (n,)), ("gbar", lambda n, m: (n,)),
    ("M", lambda n, m: (n, n)), ("C", lambda n, m: (n, n)), ("C_mu", lambda n, m: (n,)),
    ("g", lambda n, m: (n,)),
)
FUSED = (("xi", "m"), ("J", "mn"), ("M", "nn"), ("C_mu", "n"), ("g", "n"), ("q_dot", "n"))
EVAL_KEYS = ("xi", "J", "T", "T_dot", "Mbar", "Cbar", "gbar", "M", "C", "g")


def coordinate_rates(q, mu) -> np.ndarray:
    """q_dot = T(q) mu (eq. 4), numerically."""
    q, mu = np.asarray(q, float), np.asarray(mu, float)
    c, s = np.cos(q[3]), np.sin(q[3])
    qdot = mu.copy()
    qdot[0], qdot[1] = c * mu[0] - s * mu[1], s * mu[0] + c * mu[1]
    return qdot


def _fused_shape(code, n, m):
    return tuple({"m": m, "n": n}[c] for c in code)


class Backend:
    """Base: subclasses implement ``_evaluate(q, mu, qdot) -> dict``."""

    name = ""

    def __init__(self, desc: RobotDescription, values: dict):
        self.desc, self.values = desc, values
        self.n, self.m = desc.n, 4

    def evaluate(self, q, mu) -> dict:
        q, mu = np.asarray(q, float), np.asarray(mu, float)
        return self._evaluate(q, mu, coordinate_rates(q, mu))


class SympyBackend(Backend):
    name = "sympy"

    @cached_property
    def _functions(self):
        import sympy as sp

        from amgen.derive import derive_model

        model = derive_model(self.desc)
        s = model.symbols
        args = (s.q, s.mu, s.qdot, s.parameters)
        exprs = {"xi": model.xi, "J": model.J, "T": model.T, "T_dot": model.T_dot,
                 "q_dot": model.T * sp.Matrix(s.mu), "Mbar": model.dynamics.Mbar, "Cbar": model.dynamics.Cbar,
                 "Cbar_qdot": model.dynamics.Cbar_qdot, "gbar": model.dynamics.gbar, "M": model.reference.M,
                 "C": model.reference.C, "C_mu": model.reference.C_mu, "g": model.reference.g}
        return {k: sp.lambdify(args, e, modules="numpy", cse=True) for k, e in exprs.items()}

    def _evaluate(self, q, mu, qdot):
        p = parameter_vector(self.desc, self.values)
        out = {k: np.array(f(q, mu, qdot, p), dtype=float) for k, f in self._functions.items()}
        out = {k: v.reshape(-1) if v.ndim == 2 and v.shape[1] == 1 else v for k, v in out.items()}
        out.update({f"fused.{k}": out[k] for k, _ in FUSED})
        return out


class PythonBackend(Backend):
    name = "python"

    @cached_property
    def module(self):
        return build.python_module(self.desc, f"am_{self.desc.name}")

    def _evaluate(self, q, mu, qdot):
        mod = self.module
        pp = mod.prepare(self.values)
        out = {"xi": mod.task_pose(q, pp), "J": mod.task_jacobian(q, pp), "T": mod.velocity_transform(q, pp),
               "T_dot": mod.velocity_transform_dot(q, mu, pp), "q_dot": mod.coordinate_rates(q, mu, pp),
               "Mbar": mod.mass_matrix_bar(q, pp), "Cbar": mod.coriolis_matrix_bar(q, qdot, pp),
               "Cbar_qdot": mod.coriolis_bar_qdot(q, qdot, pp), "gbar": mod.gravity_bar(q, pp),
               "M": mod.mass_matrix(q, pp), "C": mod.coriolis_matrix(q, mu, pp), "C_mu": mod.coriolis_mu(q, mu, pp),
               "g": mod.gravity(q, pp)}
        fused = mod.fused_terms(q, mu, pp)
        out.update({f"fused.{k}": v for (k, _), v in zip(FUSED, fused)})
        return out


class CBackend(Backend):
    """The generated C, double (default) or float (``precision="float"``)."""

    name = "c"

    def __init__(self, desc, values, precision: str = "double"):
        super().__init__(desc, values)
        self.precision = precision
        self.real = ctypes.c_float if precision == "float" else ctypes.c_double
        self.dtype = np.float32 if precision == "float" else np.float64

    @cached_property
    def library(self):
        directory = build.build(build.generated_tree(self.desc), self.precision)
        return ctypes.CDLL(str(build.shared_library(directory, f"am_{self.desc.name}")))

    @cached_property
    def _structs(self):
        n, real = self.n, self.real
        fields = [(p.name, real * n if p.is_vector else real) for p in self.desc.parameters]
        params = type("Params", (ctypes.Structure,), {"_fields_": fields})
        nk = PythonBackend(self.desc, self.values).module.NK
        prepared = type("Prepared", (ctypes.Structure,), {"_fields_": [("params", params), ("k", real * nk)]})
        return params, prepared

    def prepared(self):
        params_t, prepared_t = self._structs
        p = params_t()
        for name, value in self.values.items():
            setattr(p, name, (self.real * self.n)(*value) if name in GAIN_NAMES else value)
        pp = prepared_t()
        status = getattr(self.library, f"am_{self.desc.name}_prepare")(ctypes.byref(p), ctypes.byref(pp))
        if status != 0:
            raise ValueError(f"am_{self.desc.name}_prepare returned status {status}")
        return pp

    def _call(self, function, inputs, shapes, pp):
        arrays = [np.ascontiguousarray(x, dtype=self.dtype) for x in inputs]
        outs = [np.zeros(shape, dtype=self.dtype) for shape in shapes]
        pointer = ctypes.POINTER(self.real)
        args = [a.ctypes.data_as(pointer) for a in arrays] + [ctypes.byref(pp)] + [o.ctypes.data_as(pointer) for o in outs]
        getattr(self.library, f"am_{self.desc.name}_{function}")(*args)
        return [o.astype(float) for o in outs]

    def _evaluate(self, q, mu, qdot):
        pp = self.prepared()
        n, m = self.n, self.m
        calls = {"xi": ("task_pose", (q,)), "J": ("task_jacobian", (q,)), "T": ("velocity_transform", (q,)),
                 "T_dot": ("velocity_transform_dot", (q, mu)), "q_dot": ("coordinate_rates", (q, mu)),
                 "Mbar": ("mass_matrix_bar", (q,)), "Cbar": ("coriolis_matrix_bar", (q, qdot)),
                 "Cbar_qdot": ("coriolis_bar_qdot", (q, qdot)), "gbar": ("gravity_bar", (q,)),
                 "M": ("mass_matrix", (q,)), "C": ("coriolis_matrix", (q, mu)), "C_mu": ("coriolis_mu", (q, mu)),
                 "g": ("gravity", (q,))}
        shapes = dict((k, f(n, m)) for k, f in OUTPUTS)
        out = {k: self._call(fn, args, [shapes[k]], pp)[0] for k, (fn, args) in calls.items()}
        fused = self._call("fused_terms", (q, mu), [_fused_shape(c, n, m) for _, c in FUSED], pp)
        out.update({f"fused.{k}": v for (k, _), v in zip(FUSED, fused)})
        return out


class CppBackend(Backend):
    name = "cpp"

    @cached_property
    def library(self):
        directory = build.build(build.generated_tree(self.desc), "double")
        lib = ctypes.CDLL(str(build.shared_library(directory, f"am_{self.desc.name}_eigen")))
        lib.am_eigen_evaluate.restype = ctypes.c_int
        return lib

    def _evaluate(self, q, mu, qdot):
        n, m = self.n, self.m
        shapes = [(k, f(n, m)) for k, f in OUTPUTS] + [(f"fused.{k}", _fused_shape(c, n, m)) for k, c in FUSED]
        total = sum(int(np.prod(s)) for _, s in shapes)
        buffer = np.zeros(total)
        p = np.array(parameter_vector(self.desc, self.values), dtype=float)
        ptr = ctypes.POINTER(ctypes.c_double)
        args = [np.ascontiguousarray(x, dtype=float) for x in (p, q, mu, qdot)]
        status = self.library.am_eigen_evaluate(*[a.ctypes.data_as(ptr) for a in args], buffer.ctypes.data_as(ptr))
        if status != 0:
            raise ValueError("am::prepare rejected the parameters")
        out, i = {}, 0
        for key, shape in shapes:
            size = int(np.prod(shape))
            out[key] = buffer[i:i + size].reshape(shape)
            i += size
        return out


class CasadiBackend(Backend):
    name = "casadi"

    @cached_property
    def model(self):
        from .casadi_model import CasadiModel

        return CasadiModel(self.desc)

    def _evaluate(self, q, mu, qdot):
        r = self.model.evaluate(q, mu, self.values)
        out = {k: np.asarray(r[k], float) for k, _ in OUTPUTS if k in r}
        out["q_dot"] = out["T"] @ mu
        fused = self.model.functions()["fused_terms"](q, mu, self.model.parameter_vector(self.values))
        out.update({f"fused.{k}": np.array(v, float).reshape(_fused_shape(c, self.n, self.m))
                    for (k, c), v in zip(FUSED, fused)})
        return out


def backend(name: str, desc: RobotDescription, values: dict, **options) -> Backend:
    classes = {"sympy": SympyBackend, "python": PythonBackend, "c": CBackend, "cpp": CppBackend,
               "casadi": CasadiBackend}
    return classes[name](desc, values, **options)
