"""CPython's garbage collector during symbolic work: fewer, larger collections.

A derivation and its CSE allocate millions of small objects that live until the end (SymPy's
expression trees, the ring's polynomial terms); with CPython's default thresholds, (700, 10, 10),
a young collection runs every 700 allocations and the survivors are traversed again in the
older generations. :func:`symbolic_work` raises the first threshold to 10,000 for its block and
restores the caller's thresholds after it. Measured on 2026-12-22 (2 cores): `amgen generate`
of the bundled robots 5.96 -> 5.56 s of wall time, 10.99 -> 10.11 s of CPU (medians of 8
interleaved runs), the issue's 7-joint chain arm 13.1 -> 11.0 s (means of 2), the ``yx``
7-joint arm 42.9 -> 38.1 s. Peak memory stays: the ring arithmetic releases its polynomials
itself (:func:`amgen.derive.simplify.ring_polynomial`; left to the collector, they had taken the
``yx`` arm from 310 to 410 MB).
"""

from __future__ import annotations

import contextlib
import gc

THRESHOLDS = (10_000, 10, 10)  # gc.set_threshold's three generations


@contextlib.contextmanager
def symbolic_work():
    """The collector's :data:`THRESHOLDS` in the block (forked workers started in it inherit
    them), the previous ones after it; nested blocks are harmless."""
    previous = gc.get_threshold()
    gc.set_threshold(*THRESHOLDS)
    try:
        yield
    finally:
        gc.set_threshold(*previous)
