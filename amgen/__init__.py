"""amgen: symbolic code generation for aerial manipulators.

    import amgen
    robot = amgen.load_robot("paper")                   # or the path of your description
    amgen.generate([robot], "my_generated")             # C99, numpy Python, C++/Eigen
    model = amgen.load_model(robot, backend="c")        # the compiled C (or "python", ...)
    out = model.evaluate(q, mu)                         # {"M": ..., "C_mu": ..., "g": ...}
    run = amgen.simulate("paper-trajectory")            # closed loop, eqs. 63, 78, 90
    result = amgen.identify("log.csv", robot="hexacopter-flight")   # eqs. 51-53
    study = amgen.montecarlo("paper-trajectory", 100, "out/mc")    # Dask; eq. 89 per run

See :mod:`amgen.api`; the subpackages follow the pipeline: ``model`` (descriptions, parameters)
-> ``derive`` (SymPy) -> ``codegen`` (IR, printers, templates) -> ``runtime`` (build, load) ->
``checks`` (backends, verify), with ``control`` and ``identification`` on top.
"""

import os

__version__ = "0.2.0"

# SymPy remembers the results of its constructors in an LRU cache, sized when SymPy is first
# imported (1000 entries by default). The derivation and its CSE rebuild the same subexpressions
# far more often than that: 100,000 entries take 6-10 % off `amgen generate`'s CPU and add 5-21 MB
# (README, Derivation). A SYMPY_CACHE_SIZE of the user's own is left as it is.
os.environ.setdefault("SYMPY_CACHE_SIZE", "100000")

from amgen.api import (  # noqa: E402
    generate,
    identify,
    load_model,
    load_robot,
    montecarlo,
    simulate,
)

__all__ = [
    "__version__",
    "generate",
    "identify",
    "load_model",
    "load_robot",
    "montecarlo",
    "simulate",
]
