"""Batch evaluation: the generated Python functions at arrays of states (shape (N, n)), the C
``..._batch`` entry points of the fused functions, and ``amgen eval`` on top of them.

A batch gives, state by state, what the single-state call gives (same expressions, elementwise);
single-state calls are untouched by the batch path.
"""

import ctypes

import numpy as np
import pytest

from amgen.checks.backends import CBackend, PythonBackend
from amgen.codegen.manifest import FUNCTIONS
from amgen.model.description import bundled_robots, load_description
from amgen.runtime.loader import python_module

ROBOTS = bundled_robots()
COUNT = 25


def module(name):
    return python_module(load_description(name))


def states(n, count=COUNT, seed=1):
    rng = np.random.default_rng(seed)
    keys = ("q", "mu", "qdot", "mu_dot", "mu_ref")
    return {key: rng.uniform(-1.5, 1.5, (count, n)) for key in keys}


def as_tuple(result):
    return result if isinstance(result, tuple) else (result,)


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_function_of_a_state_gives_per_state_results_in_a_batch(robot):
    mod = module(robot)
    pp = mod.prepare()
    arrays = states(mod.NQ)
    for f in FUNCTIONS:
        if not f.inputs:
            continue
        fn = getattr(mod, f.name)
        batched = as_tuple(fn(*[arrays[i] for i in f.inputs], pp))
        assert len(batched) == len(f.outputs)
        for s in range(COUNT):
            single = as_tuple(fn(*[arrays[i][s] for i in f.inputs], pp))
            for b, x in zip(batched, single):
                assert b.shape == (COUNT, *x.shape), f.name
                scale = max(1.0, float(np.max(np.abs(x))))
                np.testing.assert_allclose(b[s], x, rtol=0, atol=4e-16 * scale, err_msg=f.name)


def test_batch_of_one_and_shape_errors():
    mod = module("paper")
    pp = mod.prepare()
    q, mu = np.full((1, 7), 0.3), np.full((1, 7), -0.2)
    batched = mod.fused_terms(q, mu, pp)
    single = mod.fused_terms(q[0], mu[0], pp)
    for b, x in zip(batched, single):
        assert b.shape == (1, *x.shape)
        np.testing.assert_allclose(b[0], x, rtol=0, atol=1e-15 * max(1.0, np.max(np.abs(x))))
    with pytest.raises(ValueError, match="shape"):
        mod.fused_terms(np.zeros((3, 7)), np.zeros((2, 7)), pp)
    with pytest.raises(ValueError, match="shape"):
        mod.mass_matrix(np.zeros((3, 6)), pp)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_single_state_of_another_length_is_refused(robot):
    """Every generated function of a state refuses a single state whose length is not the
    robot's n, naming the input (a [q; mu] of 2n entries given as q would otherwise be read as q
    silently), and a batch beside a single state (the first input decides which it is)."""
    mod = module(robot)
    pp, n = mod.prepare(), mod.NQ
    for f in FUNCTIONS:
        for wrong, length in enumerate((n - 1, 2 * n)):
            inputs = [np.zeros(n) for _ in f.inputs]
            if not inputs:
                continue
            bad = -1 if wrong else 0  # the first input, then the last
            inputs[bad] = np.zeros(length)
            name = f.inputs[bad]
            message = rf"^{name}: a state needs {n} entries, got shape \({length},\)$"
            with pytest.raises(ValueError, match=message):
                getattr(mod, f.name)(*inputs, pp)
        if len(f.inputs) > 1:  # one state and a batch of n states mixed: not read as a state
            inputs = [np.zeros(n)] + [np.zeros((n, n)) for _ in f.inputs[1:]]
            message = rf"^{f.inputs[1]}: a state needs {n} entries, got shape \({n}, {n}\)$"
            with pytest.raises(ValueError, match=message):
                getattr(mod, f.name)(*inputs, pp)


@pytest.mark.parametrize("name", ["fused_terms", "joint_space_terms"])
def test_c_batch_entry_points_equal_the_single_calls(name):
    desc = load_description("paper")
    c = CBackend(desc, desc.defaults())
    pp = c.model.prepare(c.values)
    arrays = states(7, count=5, seed=2)
    spec = next(f for f in FUNCTIONS if f.name == name)
    inputs = [np.ascontiguousarray(arrays[i]) for i in spec.inputs]
    sizes = [int(np.prod([{"m": 4, "n": 7}[ch] for ch in o.shape])) for o in spec.outputs]
    outs = [np.full((5, size), np.nan) for size in sizes]
    ptr = ctypes.POINTER(ctypes.c_double)
    skip = 1  # one output left NULL: skipped
    args = [x.ctypes.data_as(ptr) for x in inputs] + [ctypes.byref(pp)]
    args += [None if i == skip else o.ctypes.data_as(ptr) for i, o in enumerate(outs)]
    c.model.function(f"{name}_batch")(ctypes.c_long(5), *args)
    assert np.isnan(outs[skip]).all()
    for s in range(5):
        single = c.model.call(name, [x[s] for x in inputs], pp)
        for i, (o, x) in enumerate(zip(outs, single)):
            if i != skip:
                assert np.array_equal(o[s], x.reshape(-1)), (name, s, i)


def test_eval_of_many_states_matches_state_by_state():
    desc = load_description("paper")
    backend = PythonBackend(desc, desc.defaults())
    arrays = states(7, count=6, seed=3)
    pairs = list(zip(arrays["q"], arrays["mu"]))
    many = backend.evaluate_many(pairs)
    for (q, mu), out in zip(pairs, many):
        one = backend.evaluate(q, mu)
        assert set(one) == set(out)
        for key in one:
            scale = max(1.0, float(np.max(np.abs(one[key]))))
            np.testing.assert_allclose(out[key], one[key], rtol=0, atol=1e-15 * scale, err_msg=key)
