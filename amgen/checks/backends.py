"""Five ways to evaluate a robot's model, behind one interface, for ``eval`` and ``verify``.

* ``sympy``: the derived expressions through ``sympy.lambdify`` (the derivation itself);
* ``python``: the generated numpy module;
* ``c``: the generated C99, built with CMake and loaded with ctypes (double or float);
* ``cpp``: the generated header-only C++/Eigen code through a generated C ABI;
* ``casadi``: an independent derivation with CasADi (:mod:`amgen.checks.casadi_model`).

``evaluate(q, mu)`` returns every output of the manifest's state functions
(:data:`amgen.codegen.manifest.STATE_FUNCTIONS`) by key, with Cbar evaluated at
``q_dot = T(q) mu`` and C at ``mu`` (the ``amgen eval`` contract); the fused function's outputs
are ``fused_terms.<name>``.
"""

from __future__ import annotations

import ctypes
from functools import cached_property

import numpy as np

from amgen.codegen.manifest import STATE_FUNCTIONS, state_outputs
from amgen.model.description import RobotDescription
from amgen.model.parameters import parameter_vector
from amgen.runtime import build, loader

BACKENDS = ("sympy", "python", "c", "cpp", "casadi")
EVAL_KEYS = ("xi", "J", "T", "T_dot", "Mbar", "Cbar", "gbar", "M", "C", "g")


def coordinate_rates(q, mu) -> np.ndarray:
    """q_dot = T(q) mu (eq. 4), numerically; also row by row for batches of shape (N, n)."""
    q, mu = np.asarray(q, float), np.asarray(mu, float)
    c, s = np.cos(q[..., 3]), np.sin(q[..., 3])
    qdot = mu.copy()
    qdot[..., 0] = c * mu[..., 0] - s * mu[..., 1]
    qdot[..., 1] = s * mu[..., 0] + c * mu[..., 1]
    return qdot


class Backend:
    """Base: subclasses implement ``_evaluate(q, mu, qdot) -> dict``."""

    name = ""

    def __init__(self, desc: RobotDescription, values: dict):
        self.desc, self.values = desc, values
        self.n, self.m = desc.n, 4

    def evaluate(self, q, mu) -> dict:
        q, mu = np.asarray(q, float), np.asarray(mu, float)
        return self._evaluate(q, mu, coordinate_rates(q, mu))

    def evaluate_many(self, states) -> list[dict]:
        """:meth:`evaluate` at each ``(q, mu)`` of ``states``."""
        return [self.evaluate(q, mu) for q, mu in states]


def _by_function(outputs: dict) -> dict:
    """{key: array} from {function name: [outputs]} (manifest order)."""
    return {
        f.key(o): np.asarray(v, float)
        for f in STATE_FUNCTIONS
        for o, v in zip(f.outputs, outputs[f.name])
    }


class SympyBackend(Backend):
    name = "sympy"

    @cached_property
    def _functions(self):
        import sympy as sp
        from amgen.derive import derive_model

        from amgen.codegen.functions import expressions

        model = derive_model(self.desc)
        s = model.symbols
        exprs = expressions(model)
        args = (s.q, s.mu, s.qdot, s.parameters)
        names = {o.name for f in STATE_FUNCTIONS for o in f.outputs}
        return {k: sp.lambdify(args, exprs[k], modules="numpy", cse=True) for k in sorted(names)}

    def _evaluate(self, q, mu, qdot):
        p = parameter_vector(self.desc, self.values)
        values = {}
        for name, f in self._functions.items():
            v = np.array(f(q, mu, qdot, p), dtype=float)
            values[name] = v.reshape(-1) if v.ndim == 2 and v.shape[1] == 1 else v
        return _by_function({f.name: [values[o.name] for o in f.outputs] for f in STATE_FUNCTIONS})


class PythonBackend(Backend):
    name = "python"

    @cached_property
    def module(self):
        return loader.python_module(self.desc)

    def _evaluate(self, q, mu, qdot):
        mod = self.module
        pp = mod.prepare(self.values)
        arrays = {"q": q, "mu": mu, "qdot": qdot}
        outputs = {}
        for f in STATE_FUNCTIONS:
            result = getattr(mod, f.name)(*[arrays[i] for i in f.inputs], pp)
            outputs[f.name] = list(result) if len(f.outputs) > 1 else [result]
        return _by_function(outputs)

    def evaluate_many(self, states) -> list[dict]:
        """All states in one batch call per function (the modules' vectorized path)."""
        states = list(states)
        if not states:
            return []
        mod = self.module
        pp = mod.prepare(self.values)
        q = np.array([s[0] for s in states], dtype=float).reshape(len(states), self.n)
        mu = np.array([s[1] for s in states], dtype=float).reshape(len(states), self.n)
        qdot = coordinate_rates(q, mu)
        arrays = {"q": q, "mu": mu, "qdot": qdot}
        batched = {}
        for f in STATE_FUNCTIONS:
            result = getattr(mod, f.name)(*[arrays[i] for i in f.inputs], pp)
            batched[f.name] = list(result) if len(f.outputs) > 1 else [result]
        return [
            _by_function({name: [v[i] for v in values] for name, values in batched.items()})
            for i in range(len(states))
        ]


class CBackend(Backend):
    """The generated C, double (default) or float (``precision="float"``)."""

    name = "c"

    def __init__(self, desc, values, precision: str = "double"):
        super().__init__(desc, values)
        self.model = loader.CModel(desc, precision)

    def _evaluate(self, q, mu, qdot):
        pp = self.model.prepare(self.values)
        arrays = {"q": q, "mu": mu, "qdot": qdot}
        return _by_function(
            {
                f.name: self.model.call(f.name, [arrays[i] for i in f.inputs], pp)
                for f in STATE_FUNCTIONS
            }
        )


class CppBackend(Backend):
    name = "cpp"

    @cached_property
    def library(self):
        directory = build.build(loader.generated_tree(self.desc), "double", bindings=True)
        lib = ctypes.CDLL(str(build.shared_library(directory, f"am_{self.desc.name}_eigen")))
        lib.am_eigen_evaluate.restype = ctypes.c_int
        return lib

    def _evaluate(self, q, mu, qdot):
        outputs = state_outputs(self.n, self.m)
        buffer = np.zeros(sum(int(np.prod(shape)) for *_, shape in outputs))
        p = np.array(parameter_vector(self.desc, self.values), dtype=float)
        ptr = ctypes.POINTER(ctypes.c_double)
        args = [np.ascontiguousarray(x, dtype=float) for x in (p, q, mu, qdot)]
        status = self.library.am_eigen_evaluate(
            *[a.ctypes.data_as(ptr) for a in args], buffer.ctypes.data_as(ptr)
        )
        if status != 0:
            raise ValueError("am::prepare rejected the parameters")
        out, i = {}, 0
        for _, _, key, shape in outputs:
            size = int(np.prod(shape))
            out[key] = buffer[i : i + size].reshape(shape)
            i += size
        return out


class CasadiBackend(Backend):
    name = "casadi"

    @cached_property
    def model(self):
        from amgen.checks.casadi_model import CasadiModel

        return CasadiModel(self.desc)

    def _evaluate(self, q, mu, qdot):
        return self.model.evaluate_manifest(q, mu, self.values)


def backend(name: str, desc: RobotDescription, values: dict, **options) -> Backend:
    classes = {
        "sympy": SympyBackend,
        "python": PythonBackend,
        "c": CBackend,
        "cpp": CppBackend,
        "casadi": CasadiBackend,
    }
    return classes[name](desc, values, **options)
