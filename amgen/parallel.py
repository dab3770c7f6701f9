"""Independent pieces of one robot's derivation and code generation in forked processes.

``forked_map(function, items, workers)`` is ``[function(x) for x in items]`` run by a
``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes started by ``fork``
(:func:`process_pool`: an error or an interruption ends them at once): the
function and the (large, symbolic) data it refers to are inherited by the fork instead of being
pickled; only the items (small keys) and the results travel. The results are those of the serial
loop, in order, so what the callers build does not depend on ``workers``. Serial when
``workers`` is 1, when there is one item, where ``fork`` does not exist, and in a daemon process
(a pool's worker, which may not start processes of its own).

``amgen generate`` of several robots runs them in parallel processes, one robot alone gets all the
workers here (``codegen.emit.generate_tree``).

The results come back pickled with SymPy's sums, products and powers rebuilt from their
arguments as they are (:class:`_ResultPickler`): the default unpickling calls their
constructors, which canonicalize the arguments all over again (0.73 of a 6-joint chain's 2.5 s
of functions' CSE wall time went to unpickling; 0.18 s this way). The rebuilt expressions are
equal to the sent, and the sums and products are :func:`amgen.interning.interned`: one object
for the equal subexpressions of different results (each result is a pickle of its own) and of
this process. Without it, the caller's dictionaries over several results compared distinct
equal trees level by level: in a 7-joint arm's ``amgen generate``, 1.46 million recursive
``Basic.__eq__`` calls (0.06 million with it), and this process's Python calls 27.7 -> 21.4
million (so101 21.5 -> 19.2, hextilt 4.9 -> 4.6; ``python benchmarks/stages.py --calls
--workers 2``, 2026-12-24).

The caller's objects are frozen (``gc.freeze``) while the workers are forked and run: a worker's
full collections then skip the inherited heap instead of traversing it and writing to its
objects' headers (which copies each page the fork shared). so101's ``amgen generate``: the
workers' full collections 4 -> 0 (0.75 s of collection), the minor page faults of all its
processes 398 -> 351 thousand; the ``yx`` 7-joint arm's collections 2.0 -> 0.4 s, its faults 330
-> 284 thousand (``gc.callbacks``, ``/usr/bin/time``, 2026-12-24; the same files).

While a pool is open, BLAS (numpy's OpenBLAS) runs one thread in this process and in each
worker (``threadpoolctl``): the processes already fill the cores, and OpenBLAS's threads wait
for work by spinning, on the cores the workers need. so101's identifiability SVD, run here
while the workers form the CSE, took 0.83 s with its default two threads and 0.12-0.15 s with
one (2026-12-25). Whole runs of ``amgen generate`` alternating with and without the limit moved
within the host's noise (``benchmarks/README.md``, "One BLAS thread while the workers
compute").
"""

from __future__ import annotations

import contextlib
import gc
import io
import multiprocessing
import pickle
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

from amgen.interning import interned

_TASK: tuple = ()  # (function,) of the running map, read by the forked workers
_SUBMITTING: list[bool] = []  # not empty while a pool's submit runs (the first one forks)


def _run(item) -> bytes:
    buffer = io.BytesIO()
    _ResultPickler(buffer).dump(_TASK[0](item))
    return buffer.getvalue()


def _power(base, exponent):
    import sympy as sp

    return sp.Pow(base, exponent, evaluate=False)


class _ResultPickler(pickle.Pickler):
    def __init__(self, file):
        import sympy as sp  # loaded already: only the symbolic work is forked

        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self._assoc, self._pow = (sp.Add, sp.Mul), sp.Pow

    def reducer_override(self, obj):
        kind = type(obj)
        if kind in self._assoc and obj.is_commutative:
            return interned, (kind, obj.args)  # not canonicalized again
        if kind is self._pow:
            return _power, obj.args
        return NotImplemented


def forked_map(
    function: Callable, items: Sequence, workers: int, meanwhile: Callable | None = None
) -> tuple[list, object]:
    """``([function(x) for x in items], meanwhile())``: ``meanwhile`` (if given) runs in this
    process while the workers compute, for work that must stay here (it may change state the
    caller keeps). Items are handed out in the order given: put the largest first."""
    global _TASK
    if (
        workers <= 1
        or len(items) <= 1
        or "fork" not in multiprocessing.get_all_start_methods()
        or multiprocessing.current_process().daemon  # a daemon may not start processes
    ):
        return [function(x) for x in items], meanwhile() if meanwhile else None
    _TASK = (function,)
    gc.freeze()
    try:
        with process_pool(workers, multiprocessing.get_context("fork")) as pool:
            futures = [pool.submit(_run, x) for x in items]
            here = meanwhile() if meanwhile else None
            return [pickle.loads(f.result()) for f in futures], here
    finally:
        gc.unfreeze()
        _TASK = ()


@contextlib.contextmanager
def process_pool(workers: int, context=None):
    """A ``ProcessPoolExecutor`` for workers that only compute (they write nothing): leaving the
    block by an exception (an error, Ctrl-C, SIGTERM, a worker's error) kills the workers and
    drops the tasks not started. The executor's own exit would wait for every task submitted,
    minutes for a large robot: ``timeout 420 amgen generate`` of a 14-joint arm kept computing
    after its SIGTERM until killed. While it is open, this process and the workers run BLAS on
    one thread."""
    pool = _Pool(workers, context, initializer=_one_blas_thread)
    try:
        with _one_blas_thread():
            yield pool
    except BaseException:
        # Python 3.14 has ``terminate_workers``; before it, the executor's processes. Their
        # deaths break the pool: its thread then reaps them and ends, which shutdown waits for
        for process in list(pool._processes.values()):
            process.kill()
        pool.shutdown(cancel_futures=True)
        raise
    pool.shutdown()


class _Pool(ProcessPoolExecutor):
    """A pool that says when it submits (:func:`forking`): its first submit forks the workers."""

    def submit(self, *args, **kwargs):
        _SUBMITTING.append(True)
        try:
            return super().submit(*args, **kwargs)
        finally:
            _SUBMITTING.pop()


def forking() -> bool:
    """Whether a pool of :func:`process_pool` may be forking its workers. A signal handler's
    exception raised now could be raised in the fork's callbacks (``os.register_at_fork``), which
    swallow it: CI's ``amgen generate`` lost a memory budget's exception in logging's, which was
    left holding its lock (2026-12-25)."""
    return bool(_SUBMITTING)


def _one_blas_thread():
    """BLAS limited to one thread in this process (also a context manager: the limit is lifted
    on leaving it). numpy is loaded first: only the libraries loaded are limited."""
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")
