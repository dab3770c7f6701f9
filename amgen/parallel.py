"""Independent pieces of one robot's derivation and code generation in forked processes.

``forked_map(function, items, workers)`` is ``[function(x) for x in items]`` run by a
``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes started by ``fork``: the
function and the (large, symbolic) data it refers to are inherited by the fork instead of being
pickled; only the items (small keys) and the results travel. The results are those of the serial
loop, in order, so what the callers build does not depend on ``workers``. Serial when
``workers`` is 1, when there is one item, where ``fork`` does not exist, and in a daemon process
(a pool's worker, which may not start processes of its own).

``amgen generate`` of several robots runs them in parallel processes and keeps each robot's work
serial; one robot alone gets the workers here (``codegen.emit.generate_tree``).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

_TASK: tuple = ()  # (function,) of the running map, read by the forked workers


def _run(item):
    return _TASK[0](item)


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
    try:
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(_run, x) for x in items]
            here = meanwhile() if meanwhile else None
            return [f.result() for f in futures], here
    finally:
        _TASK = ()
