"""One object for equal SymPy sums and products, in the whole process.

SymPy's constructors are cached: an expression built twice by them is one object. amgen builds
sums and products without the constructors where the arguments are canonical already (the
derivation's collected forms, :func:`amgen.derive.simplify.assembled`; the results that forked
workers send back, :mod:`amgen.parallel`), and gets the same from :func:`interned`. Dictionaries
and sets then find an equal expression by its identity; two equal objects that are distinct are
compared by ``Basic.__eq__``, which walks both trees down to their leaves wherever their subtrees
are distinct objects too.
"""

from __future__ import annotations

import functools


@functools.lru_cache(maxsize=100_000)  # the size amgen gives SymPy's own cache (amgen/__init__.py)
def interned(cls, args: tuple):
    """The sum or product (``cls``: ``sp.Add`` or ``sp.Mul``) of the commuting, canonical
    ``args`` in the order given, one object for equal arguments."""
    return cls._from_args(args, is_commutative=True)
