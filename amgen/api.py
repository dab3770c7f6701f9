"""The Python API: what the command line does, as functions (the CLI is a thin layer over them).

Each function imports what it needs when called, so ``import amgen`` stays cheap.
"""

from __future__ import annotations

from pathlib import Path


def load_robot(spec: str | Path | None = None):
    """A validated robot description: a bundled name (``"paper"``, the default) or a TOML file."""
    from amgen.model.description import load_description

    return load_description(spec)


def _robot(robot):
    return load_robot(robot) if robot is None or isinstance(robot, (str, Path)) else robot


def generate(robots, out: str | Path) -> list[str]:
    """Derive each robot (eqs. 4-53) and write its C99, Python and C++ code into ``out``
    (replaced atomically); returns the files written, relative to ``out``."""
    from amgen.codegen.emit import generate_tree, write_tree

    descriptions = [_robot(r) for r in ([robots] if isinstance(robots, (str, Path)) else robots)]
    files = generate_tree(descriptions)
    write_tree(files, Path(out))
    return sorted(files)


def load_model(robot=None, backend: str = "python", params: dict | None = None, **options):
    """The robot's generated model (``backend``: ``python``, ``c``, ``cpp``, ``sympy`` or
    ``casadi``), with parameter values over the description's defaults. Its
    ``evaluate(q, mu)`` returns every quantity by name: xi, J, T, T_dot, q_dot, Mbar, Cbar,
    Cbar_qdot, gbar (eqs. 3-33), M, C, C_mu, g (eqs. 48-50), ``fused_terms.<name>`` and mu_dot
    (eq. 49 solved for the acceleration at the command of ``evaluate(q, mu, mu_ref)``, zero if
    left out)."""
    from amgen.checks.backends import backend as make_backend
    from amgen.model.parameters import resolve_parameters

    desc = _robot(robot)
    return make_backend(backend, desc, resolve_parameters(desc, params), **options)


def simulate(
    scenario: str | Path,
    robot=None,
    backend: str = "c",
    compensation: str = "on",
    disturbance: str | None = None,
    seed: int = 1,
    params: str | Path | None = None,
    precision: str = "double",
    delay_compensation: str = "ignore",
):
    """One closed-loop run (eqs. 63, 78, 90 on the plant of eq. 49) of a bundled scenario or a
    scenario file, with the options of ``amgen simulate`` (``--precision``: ``double`` or
    ``float``, the C loop's arithmetic; ``--delay-compensation``: ``ignore`` or ``predict``);
    ``run.summary`` has the errors, ``run.log`` every control instant."""
    from amgen.control.simulate import run_scenario

    robot = str(robot.path) if hasattr(robot, "path") else robot
    return run_scenario(
        str(scenario),
        robot,
        backend,
        compensation,
        disturbance,
        seed,
        None if params is None else str(params),
        precision,
        delay_compensation,
    )


def identify(
    log: str | Path,
    robot=None,
    method: str = "lsq",
    lam: float | None = None,
    fraction: float | None = None,
    start: float = 0.0,
    delay: str = "auto",
    loss: str = "huber",
):
    """Identify the base parameters theta of ``mu_ref(t - d) = Y theta`` (eqs. 51-53) and the
    per-channel input delay d (``delay="none"``: the paper's model) from the part of a log from
    ``start`` over ``fraction`` of its samples."""
    from amgen.identification.fit import Options, identify_file

    result, _ = identify_file(
        _robot(robot), log, method, lam, fraction, start, Options(delay=delay, loss=loss)
    )
    return result


def montecarlo(
    scenario: str | Path,
    runs: int,
    out: str | Path,
    robot=None,
    seed: int = 1,
    vary: str | Path | None = None,
    compensation: str | None = None,
    scheduler: str | None = None,
    workers: int = 2,
    quiet: bool = True,
    duration: float | None = None,
) -> dict:
    """A Monte-Carlo study on Dask (``amgen montecarlo``): ``out/runs.parquet``, figures,
    ``report.md``; returns the summary (quantiles, the check of eq. 89, wall times)."""
    from amgen.control.montecarlo import run_study

    robot = str(robot.path) if hasattr(robot, "path") else robot
    return run_study(
        str(scenario),
        runs,
        Path(out),
        robot=robot,
        seed=seed,
        vary_file=None if vary is None else str(vary),
        compensation=compensation,
        scheduler=scheduler,
        workers=workers,
        quiet=quiet,
        duration=duration,
    )
