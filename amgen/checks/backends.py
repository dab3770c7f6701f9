"""Five ways to evaluate a robot's model, behind one interface, for ``eval`` and ``verify``.

* ``sympy``: the derived expressions through ``sympy.lambdify`` (the derivation itself);
* ``python``: the generated numpy module;
* ``c``: the generated C99, built with CMake and loaded with ctypes (double or float);
* ``cpp``: the generated header-only C++/Eigen code through a generated C ABI;
* ``casadi``: an independent derivation with CasADi (:mod:`amgen.checks.casadi_model`).

``evaluate(q, mu, mu_ref)`` returns every output of the manifest's state functions
(:data:`amgen.codegen.manifest.STATE_FUNCTIONS`) by key, with Cbar evaluated at
``q_dot = T(q) mu`` and C at ``mu`` (the ``amgen eval`` contract); the fused function's outputs
are ``fused_terms.<name>``. ``mu_dot`` (forward dynamics, eq. 49) is at the command ``mu_ref``,
zero unless given.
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
    """Base: subclasses implement ``_evaluate(arrays) -> dict`` (arrays: q, mu, qdot, mu_ref)."""

    name = ""

    def __init__(self, desc: RobotDescription, values: dict):
        self.desc, self.values = desc, values
        self.n, self.m = desc.n, 4

    def evaluate(self, q, mu, mu_ref=None) -> dict:
        return self._evaluate(_arrays(q, mu, mu_ref))

    def evaluate_many(self, states) -> list[dict]:
        """:meth:`evaluate` at each ``(q, mu)`` or ``(q, mu, mu_ref)`` of ``states``."""
        return [self.evaluate(*state) for state in states]


def _arrays(q, mu, mu_ref=None) -> dict:
    """The inputs of the state functions: q, mu, q_dot = T(q) mu and mu_ref (zero if None)."""
    q, mu = np.asarray(q, float), np.asarray(mu, float)
    mu_ref = np.zeros_like(mu) if mu_ref is None else np.asarray(mu_ref, float)
    return {"q": q, "mu": mu, "qdot": coordinate_rates(q, mu), "mu_ref": mu_ref}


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
        from amgen.codegen.functions import command_symbols, expressions

        model = loader.derived_model(self.desc)
        s = model.symbols
        exprs = expressions(model)
        system = exprs.pop("mu_dot")  # forward dynamics: solved numerically, see _evaluate
        exprs.update(A=system.A, b=system.b)
        args = (s.q, s.mu, s.qdot, command_symbols(self.n), s.parameters)
        names = {o.name for f in STATE_FUNCTIONS for o in f.outputs} - {"mu_dot"} | {"A", "b"}
        return {k: _lambdified(args, exprs[k]) for k in sorted(names)}

    def _evaluate(self, arrays):
        p = parameter_vector(self.desc, self.values)
        inputs = [arrays[i] for i in ("q", "mu", "qdot", "mu_ref")]
        values = {}
        for name, f in self._functions.items():
            v = np.array(f(*inputs, p), dtype=float)
            values[name] = v.reshape(-1) if v.ndim == 2 and v.shape[1] == 1 else v
        # eq. 49 from the derived Gp M and Gp (mu_ref - C mu - g) by LAPACK's LU with pivoting
        values["mu_dot"] = np.linalg.solve(values.pop("A"), values.pop("b"))
        return _by_function({f.name: [values[o.name] for o in f.outputs] for f in STATE_FUNCTIONS})


def _lambdified(args, matrix):
    """``sympy.lambdify(args, matrix, cse=True)`` (numpy) from the matrix's entries as a list,
    reshaped: given a matrix, lambdify first looks for its symbols with ``atoms()``, which walks
    each entry's tree once per path through it, not once per shared subtree. That walk took most
    of the 33 minutes of CPU after which an ``amgen verify`` of hextilt imported with
    ``--no-snap`` was stopped (py-spy, 2026-12-24), and 1.5 of the bundled hextilt's 9.7 s. The
    values are the same to the bit.

    The CSE is SymPy's with ``order="none"``: its default, ``"canonical"``, sorts the arguments at
    every node by their tree size counted without sharing, where the next such verify spent its
    time (py-spy, 2026-12-24); ``amgen.codegen.cse`` avoids the same cost the same way. And
    ``use_imps=False``: no ``implemented_function`` is in amgen's expressions, and looking for one
    walks every tree once per path again (where the verify after that one spent its time)."""
    import sympy as sp

    def shared(exprs):
        return sp.cse(exprs, order="none")

    entries = sp.lambdify(args, list(matrix), modules="numpy", cse=shared, use_imps=False)
    shape = matrix.shape
    return lambda *inputs: np.reshape(np.array(entries(*inputs), dtype=float), shape)


class PythonBackend(Backend):
    name = "python"

    @cached_property
    def module(self):
        return loader.python_module(self.desc)

    def _evaluate(self, arrays):
        mod = self.module
        pp = mod.prepare(self.values)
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
        columns = [
            np.array([s[i] if len(s) > i else np.zeros(self.n) for s in states], dtype=float)
            for i in range(3)
        ]
        arrays = _arrays(*[c.reshape(len(states), self.n) for c in columns])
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

    def _evaluate(self, arrays):
        pp = self.model.prepare(self.values)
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

    def _evaluate(self, arrays):
        outputs = state_outputs(self.n, self.m)
        buffer = np.zeros(sum(int(np.prod(shape)) for *_, shape in outputs))
        p = np.array(parameter_vector(self.desc, self.values), dtype=float)
        ptr = ctypes.POINTER(ctypes.c_double)
        inputs = [arrays[i] for i in ("q", "mu", "qdot", "mu_ref")]
        args = [np.ascontiguousarray(x, dtype=float) for x in (p, *inputs)]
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

    def _evaluate(self, arrays):
        q, mu, mu_ref = arrays["q"], arrays["mu"], arrays["mu_ref"]
        return self.model.evaluate_manifest(q, mu, self.values, mu_ref)


def backend(name: str, desc: RobotDescription, values: dict, **options) -> Backend:
    classes = {
        "sympy": SympyBackend,
        "python": PythonBackend,
        "c": CBackend,
        "cpp": CppBackend,
        "casadi": CasadiBackend,
    }
    return classes[name](desc, values, **options)
