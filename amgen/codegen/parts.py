"""A large function's straight-line code cut into parts of bounded size, for the compilers.

A C compiler's register allocation grows faster than linearly with the values live at once in a
function. Printed as one function, the regressor of a 7-joint arm imported from a URDF (icub's,
67,054 operations, 14,670 temporaries, every output stored after every temporary) kept up to
10,613 values live, and GCC 12 took 326 s and 5.0 GB for the robot's C file at ``-O2``; with
the regressor in parts of at most 2,000 operations, 19-28 s and 0.4 GB, and the regressor runs
faster (33 us a call against 49 in the same run; ``benchmarks/compile_parts.py``, 2026-12-25).

:func:`layout` cuts a function whose printed code has more than :data:`SPLIT_OPS` operations;
the others, every function of the bundled robots among them, stay one function. The order of
the statements is the function's own, with each output entry moved to just after the last
temporary it reads. The parts follow one another, each of at most :data:`PART_OPS` operations
(a single statement above that is a part of its own). A temporary that a later part reads is
carried there in a work array ``w``, whose slots are reused once no later part reads them.
Nothing is computed twice and no operation changes: the op count is the function's, and every
result is the same to the last bit (a double stored and loaded is the same double).
"""

from __future__ import annotations

import heapq
from collections import Counter
from dataclasses import dataclass

from .ir import Assignment, FunctionIR, count_ops

SPLIT_OPS = 4000  # the functions above are cut (the bundled robots' largest: 1,383)
PART_OPS = 2000  # the operations of one part, at most


@dataclass(frozen=True)
class Part:
    """A run of the function's statements: ``(-1, i)`` is temporary ``i``, ``(o, i)`` entry
    ``i`` of output ``o``. ``carried``: the temporaries defined here that a later part reads,
    by slot of the work array; ``reads``: those of earlier parts read here."""

    statements: tuple[tuple[int, int], ...]
    carried: dict[str, int]
    reads: dict[str, int]
    ops: Counter


@dataclass(frozen=True)
class Layout:
    parts: tuple[Part, ...]
    slots: int  # the work array's entries


def layout(fn: FunctionIR) -> Layout | None:
    """The parts of ``fn``, or None when it stays one function (:data:`SPLIT_OPS`)."""
    if fn.op_total <= SPLIT_OPS:
        return None
    index = {a.target: i for i, a in enumerate(fn.temporaries)}
    reads = {(-1, i): _temporaries_read(a.expr, index) for i, a in enumerate(fn.temporaries)}
    for o, out in enumerate(fn.outputs):
        reads.update({(o, i): _temporaries_read(e, index) for i, e in enumerate(out.entries)})
    runs, ops = _runs(fn, _ordered(fn, reads), PART_OPS)
    part_of = {i: p for p, run in enumerate(runs) for kind, i in run if kind < 0}
    last_read = {t: p for p, run in enumerate(runs) for s in run for t in reads[s]}
    slots, count = _slots(runs, last_read)
    name = [a.target for a in fn.temporaries]
    return Layout(
        tuple(
            Part(
                statements=tuple(run),
                carried={name[i]: slots[i] for kind, i in run if kind < 0 and i in slots},
                reads={
                    name[t]: slots[t]
                    for t in sorted({t for s in run for t in reads[s]})
                    if part_of[t] < p
                },
                ops=ops[p],
            )
            for p, run in enumerate(runs)
        ),
        count,
    )


def _temporaries_read(expr, index: dict[str, int]) -> tuple[int, ...]:
    return tuple(sorted(index[s.name] for s in expr.free_symbols if s.name in index))


def _ordered(fn: FunctionIR, reads: dict) -> list[tuple[int, int]]:
    """The temporaries in order, each output entry right after the last temporary it reads
    (those that read none first)."""
    after: dict[int, list] = {}
    for o, out in enumerate(fn.outputs):
        for i in range(len(out.entries)):
            after.setdefault(max(reads[o, i], default=-1), []).append((o, i))
    ordered = list(after.get(-1, []))
    for t in range(len(fn.temporaries)):
        ordered.append((-1, t))
        ordered += after.get(t, [])
    return ordered


def _runs(fn: FunctionIR, statements, part_ops: int) -> tuple[list[list], list[Counter]]:
    """``statements`` in consecutive runs of at most ``part_ops`` operations each, and the
    operations of each run."""
    runs: list[list] = []
    ops: list[Counter] = []
    for kind, i in statements:
        e = fn.temporaries[i].expr if kind < 0 else fn.outputs[kind].entries[i]
        cost = count_ops([Assignment("", e)])
        if not runs or (runs[-1] and ops[-1].total() + cost.total() > part_ops):
            runs.append([])
            ops.append(Counter())
        runs[-1].append((kind, i))
        ops[-1] += cost
    return runs, ops


def _slots(runs, last_read: dict) -> tuple[dict[int, int], int]:
    """A slot of the work array for each temporary read after its own part, the lowest free
    one; a slot is free again from the part after the last that reads its temporary."""
    free: list[int] = []
    released: dict[int, list[int]] = {}
    slots, count = {}, 0
    for p, run in enumerate(runs):
        for slot in released.pop(p, []):
            heapq.heappush(free, slot)
        for kind, t in run:
            if kind < 0 and last_read.get(t, p) > p:
                if free:
                    slots[t] = heapq.heappop(free)
                else:
                    slots[t], count = count, count + 1
                released.setdefault(last_read[t] + 1, []).append(slots[t])
    return slots, count
