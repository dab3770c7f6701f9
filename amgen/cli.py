"""The ``amgen`` command line. Bad input: one ``error:`` line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from amgen import __version__, progress
from amgen.checks.backends import BACKENDS
from amgen.errors import AmgenInputError
from amgen.identification.methods import DEFAULT_MAX_DELAY, DEFAULT_METHOD, METHODS
from amgen.model.description import bundled_robots, load_description
from amgen.model.parameter_file import load_delay, load_parameter_file

UPDATE_COMMAND = "amgen generate"


def _quiet_option(command: argparse.ArgumentParser) -> None:
    """``--quiet`` of a long command: no progress bar (amgen/progress.py; drawn only when stderr
    is a terminal)."""
    command.add_argument("--quiet", action="store_true", help="no progress bar")


def _robots(specs):
    return [load_description(s) for s in (specs or bundled_robots())]


def cmd_generate(args) -> int:
    from amgen.codegen.emit import default_output, diff_tree, generate_tree, write_tree

    if args.robot and args.out is None:
        raise AmgenInputError(
            "--robot needs --out DIR: generated/ holds exactly the bundled robots "
            f"({', '.join(bundled_robots())})"
        )
    out = Path(args.out) if args.out else default_output()
    descriptions = _robots(args.robot)
    files = generate_tree(descriptions)
    if args.check:
        diff = diff_tree(files, out)
        if diff:
            sys.stdout.write(diff)
            command = UPDATE_COMMAND + "".join(f" --robot {r}" for r in args.robot or [])
            command += f" --out {args.out}" if args.out else ""
            print(f"\n{out} is stale: run `{command}` to update it.", file=sys.stderr)
            return 1
        print(f"{out} is up to date ({len(files)} files).")
        return 0
    write_tree(files, out)
    print(f"wrote {len(files)} files to {out} ({', '.join(d.name for d in descriptions)})")
    return 0


def cmd_import_urdf(args) -> int:
    from amgen.model.urdf import import_urdf, write_description

    result = import_urdf(
        args.urdf,
        args.base,
        args.tip,
        name=args.name,
        snap=not args.no_snap,
        **({} if args.angle_tolerance is None else {"angle_tolerance": args.angle_tolerance}),
    )
    for line in result.warnings:
        print(f"amgen: warning: {line}", file=sys.stderr)
    for line in result.snapped:
        print(f"amgen: snapped: {line}", file=sys.stderr)
    if args.out:
        write_description(result.text, args.out)
        print(f"wrote {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(result.text)
    return 0


def cmd_eval(args) -> int:
    from amgen.checks.evaluate import IDENTIFIED_NOTE, evaluate_request, read_request

    desc = load_description(args.robot)
    text, source = read_request(args.input)
    identified = load_parameter_file(args.params, desc) if args.params else None
    result = evaluate_request(text, desc, args.backend, source, identified)
    if identified is not None:
        print(f"amgen: note: {IDENTIFIED_NOTE}", file=sys.stderr)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


def cmd_verify(args) -> int:
    from amgen.checks import verify

    if args.states < 1:
        raise AmgenInputError("--states must be at least 1")
    failed = 0
    for desc in _robots(args.robot):
        results = verify.run(desc, args.states, args.seed)
        print(verify.format_table(desc, results, args.states, args.seed))
        print()
        failed += sum(not r.passed for r in results)
    return 1 if failed else 0


def cmd_simulate(args) -> int:
    from amgen.control.scenario import bundled_scenarios
    from amgen.control.simulate import default_output, run_scenario, summary_line, write_outputs

    if args.list:
        for name, summary in bundled_scenarios():
            print(f"{name:20} {summary}")
        return 0
    if not args.scenario or not args.backend:
        raise AmgenInputError("simulate needs SCENARIO and --backend (or --list)")
    run = run_scenario(
        args.scenario,
        args.robot,
        args.backend,
        args.compensation,
        args.disturbance,
        args.seed,
        args.params,
        args.precision,
        args.delay_compensation,
    )
    out = Path(args.out) if args.out else default_output(run)
    write_outputs(run, out)
    print(f"{summary_line(run)} -> {out}/log.csv, summary.json")
    return 0


def cmd_firmware(args) -> int:
    from amgen.control.firmware import firmware_command

    print(firmware_command(args.scenario, args.robot, args.target, Path(args.out)))
    return 0


def cmd_pil(args) -> int:
    from amgen.control.pil import pil_command

    print(
        pil_command(
            args.scenario,
            args.robot,
            args.target,
            Path(args.out),
            args.compensation,
            args.disturbance,
            args.seed,
            args.params,
        )
    )
    return 0


def cmd_experiments(args) -> int:
    from amgen.control.experiments import run_experiments

    if args.workers < 1:
        raise AmgenInputError("--workers must be at least 1")
    out = Path(args.out)
    results = run_experiments(out, args.scenario, args.workers, args.resume)
    agreement = results["backend_agreement"]["ideal"]
    print(
        f"{len(results['runs'])} runs; C/Python agreement {agreement:.1e} (ideal) "
        f"-> {out / 'report.md'}, {out / 'results.json'}"
    )
    return 0


def cmd_montecarlo(args) -> int:
    from amgen.control.montecarlo import run_study

    out = Path(args.out or Path("out") / "montecarlo" / Path(args.scenario).stem)
    summary = run_study(
        args.scenario,
        args.runs,
        out,
        robot=args.robot,
        seed=args.seed,
        vary_file=args.vary,
        compensation=args.compensation,
        scheduler=args.scheduler,
        workers=args.workers,
        quiet=args.quiet,
        duration=args.duration,
    )
    ex = summary["execution"]
    checks = ", ".join(
        f"{label} {v['bound_check']['fraction_holds']:.1%}"
        for label, v in summary["variants"].items()
        if "bound_check" in v
    )
    print(
        f"{summary['runs']} runs in {ex['wall_seconds']:.1f} s ({ex['runs_per_second']:.2f} "
        f"runs/s); eq. 89 holds: {checks or '-'} -> {out / 'report.md'}"
    )
    return 0


def cmd_manipulability(args) -> int:
    from amgen.control.manipulability import report

    if args.starts < 1:
        raise AmgenInputError("--starts must be at least 1")
    print("\n".join(report(load_description(args.robot), args.starts, args.seed)))
    return 0


def cmd_identify(args) -> int:
    from amgen.identification.fit import (
        Options,
        identify_file,
        summary_lines,
        write_identification,
    )

    desc = load_description(args.robot)
    options = Options(
        delay=args.delay,
        max_delay=args.max_delay,
        loss=args.loss,
        drop_placeholder=not args.keep_first_sample,
    )
    result, log = identify_file(
        desc, args.log, args.method, args.lam, args.fraction, args.start, options
    )
    out = Path(args.out)
    mismatch = write_identification(out, desc, result, log)
    print("\n".join(summary_lines(desc, result, mismatch, out)))
    return 0


def cmd_excite(args) -> int:
    from amgen.identification.excitation import excite

    desc = load_description(args.robot)
    values = load_parameter_file(args.params, desc) if args.params else None
    delay = load_delay(args.params, desc) if args.params else None
    log = excite(
        desc,
        Path(args.out),
        args.kind,
        args.duration,
        args.dt,
        args.seed,
        args.noise,
        values,
        delay,
    )
    noise = " with sensor noise" if args.noise else ""
    print(f"{args.kind} excitation, {len(log.t)} samples at {args.dt} s{noise} -> {args.out}")
    return 0


def cmd_validate(args) -> int:
    from amgen.identification.validation import report_table, validate

    desc = load_description(args.robot)
    out = Path(args.out)
    report = validate(desc, args.params, args.log, args.start, out, args.stop)
    print("\n".join(report_table(report)))
    figures = ", ".join(r["figure"] for r in report["logs"])
    print(f"-> {out / 'validation.json'}, {figures}")
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="amgen", description="Symbolic code generation for aerial manipulators."
    )
    top.add_argument("--version", action="version", version=f"amgen {__version__}")
    sub = top.add_subparsers(dest="command", required=True)

    gen = sub.add_parser("generate", help="derive the model and (re)write the generated code")
    gen.add_argument(
        "--robot",
        action="append",
        metavar="FILE",
        help="a bundled name or a description file (repeatable; default: all bundled)",
    )
    gen.add_argument(
        "--out", metavar="DIR", help="output tree (default: generated/ for the bundled robots)"
    )
    gen.add_argument(
        "--check",
        action="store_true",
        help="change nothing; exit 1 with a diff if the tree is stale",
    )
    _quiet_option(gen)
    gen.set_defaults(run=cmd_generate)

    imp = sub.add_parser("import-urdf", help="write a robot description from a URDF file")
    imp.add_argument("urdf", metavar="ROBOT.urdf")
    imp.add_argument(
        "--base", required=True, metavar="LINK", help="the platform's link (usually the root)"
    )
    imp.add_argument("--tip", required=True, metavar="LINK", help="its origin is the end-effector")
    imp.add_argument("--name", help="robot name (default: the URDF's, lower case)")
    imp.add_argument("--out", metavar="robot.toml", help="output file (default: stdout)")
    imp.add_argument(
        "--no-snap", action="store_true", help="keep rounded values (1.5708 for pi/2) as they are"
    )
    imp.add_argument(
        "--angle-tolerance",
        type=float,
        metavar="RAD",
        help="snap angles within RAD of a multiple of pi/2 (default 0.0001, urdf.ANGLE_TOLERANCE)",
    )
    imp.set_defaults(run=cmd_import_urdf)

    ev = sub.add_parser("eval", help="evaluate the model at states given as JSON (prints JSON)")
    ev.add_argument(
        "--robot", metavar="FILE", help="a bundled name or a description file (default: paper)"
    )
    ev.add_argument("--backend", choices=BACKENDS, required=True)
    ev.add_argument("--input", metavar="IN.json", required=True, help="the request, or - for stdin")
    ev.add_argument(
        "--params",
        metavar="PARAMS.toml",
        help="identified parameters (amgen identify); M, C, g only",
    )
    ev.set_defaults(run=cmd_eval)

    ver = sub.add_parser(
        "verify", help="cross-check the generated code; prints a table, exit 1 on failure"
    )
    ver.add_argument(
        "--robot",
        action="append",
        metavar="FILE",
        help="a bundled name or a description file (repeatable; default: all bundled)",
    )
    ver.add_argument(
        "--states", type=int, default=1000, help="random states per check (default 1000)"
    )
    ver.add_argument("--seed", type=int, default=0)
    ver.set_defaults(run=cmd_verify)

    sim = sub.add_parser(
        "simulate", help="run one closed-loop scenario; writes DIR/log.csv and DIR/summary.json"
    )
    sim.add_argument(
        "scenario", nargs="?", metavar="SCENARIO", help="a bundled scenario name or a scenario file"
    )
    sim.add_argument("--list", action="store_true", help="print the bundled scenarios and exit")
    sim.add_argument("--robot", metavar="FILE", help="robot (default: the scenario's)")
    sim.add_argument("--backend", choices=("python", "c"))
    sim.add_argument(
        "--compensation", default="on", help="on (default), off, or switch:T (on from T seconds)"
    )
    sim.add_argument(
        "--disturbance",
        metavar="WHAT",
        help="none (default), realistic, or a comma list of wind, noise, mismatch",
    )
    sim.add_argument("--seed", type=int, default=1, help="seed of the disturbances (default 1)")
    sim.add_argument(
        "--params",
        metavar="PARAMS.toml",
        help="plant (and controller) parameters, e.g. from amgen identify",
    )
    sim.add_argument(
        "--precision",
        default="double",
        metavar="{double,float}",
        help="arithmetic of the C loop (default double; float: a single-precision FPU)",
    )
    sim.add_argument(
        "--delay-compensation",
        default="ignore",
        metavar="{ignore,predict}",
        help="with a plant delay from --params: the controller ignores it (default) or acts on "
        "the state its model predicts over the dead time",
    )
    sim.add_argument(
        "--out", metavar="DIR", help="output directory (default out/simulate/<scenario>-<backend>)"
    )
    sim.set_defaults(run=cmd_simulate)

    targets = "{cortex-m4f,cortex-m7}"
    fw = sub.add_parser(
        "firmware", help="write a self-contained Cortex-M firmware tree for a scenario"
    )
    fw.add_argument(
        "scenario", metavar="SCENARIO", help="a bundled scenario name or a scenario file"
    )
    fw.add_argument("--robot", metavar="FILE", help="robot (default: the scenario's)")
    fw.add_argument("--target", required=True, metavar=targets)
    fw.add_argument("--out", required=True, metavar="DIR")
    fw.set_defaults(run=cmd_firmware)

    pil = sub.add_parser(
        "pil", help="processor in the loop: the firmware in QEMU, the plant on the host"
    )
    pil.add_argument(
        "scenario", metavar="SCENARIO", help="a bundled scenario name or a scenario file"
    )
    pil.add_argument("--robot", metavar="FILE", help="robot (default: the scenario's)")
    pil.add_argument("--target", required=True, metavar=targets)
    pil.add_argument("--compensation", default="on", help="on (default), off, or switch:T")
    pil.add_argument(
        "--disturbance",
        metavar="WHAT",
        help="none (default), realistic, or a comma list of wind, noise, mismatch",
    )
    pil.add_argument("--seed", type=int, default=1, help="seed of the disturbances (default 1)")
    pil.add_argument("--params", metavar="PARAMS.toml", help="plant (and controller) parameters")
    pil.add_argument("--out", required=True, metavar="DIR")
    _quiet_option(pil)
    pil.set_defaults(run=cmd_pil)

    mc = sub.add_parser(
        "montecarlo", help="many runs under sampled uncertainty (Dask); checks eq. 89"
    )
    mc.add_argument(
        "scenario", metavar="SCENARIO", help="a bundled scenario name or a scenario file"
    )
    mc.add_argument("--robot", metavar="FILE", help="robot (default: the scenario's)")
    mc.add_argument("--runs", type=int, required=True, metavar="N")
    mc.add_argument("--seed", type=int, default=1, help="seed of the study (default 1)")
    mc.add_argument(
        "--vary",
        metavar="FILE.toml",
        help="what to sample per run (default: scenarios/vary/realistic.toml)",
    )
    mc.add_argument(
        "--compensation",
        metavar="LIST",
        help="comma list of on (eq. 78 as printed), current, off, switch:T "
        "(default on,current,off)",
    )
    mc.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT"
    )
    mc.add_argument("--workers", type=int, default=2, help="local Dask workers (default 2)")
    mc.add_argument("--duration", type=float, metavar="S", help="shorten the scenario to S seconds")
    mc.add_argument(
        "--out", metavar="DIR", help="output directory (default out/montecarlo/<scenario>)"
    )
    _quiet_option(mc)
    mc.set_defaults(run=cmd_montecarlo)

    man = sub.add_parser(
        "manipulability", help="arm configurations that maximize sqrt(det(J J^T)), for q_d"
    )
    man.add_argument(
        "--robot", metavar="FILE", help="a bundled name or a description file (default: paper)"
    )
    man.add_argument(
        "--starts", type=int, default=20, help="random starts of the local search (default 20)"
    )
    man.add_argument("--seed", type=int, default=0)
    man.set_defaults(run=cmd_manipulability)

    ide = sub.add_parser(
        "identify", help="identify the reference-velocity model from a log (eqs. 51-53)"
    )
    ide.add_argument(
        "log",
        metavar="LOG.csv",
        help="columns t, q0.., mu0.., mu_ref0.. (as amgen simulate/excite write)",
    )
    ide.add_argument(
        "--robot", metavar="FILE", help="a bundled name or a description file (default: paper)"
    )
    ide.add_argument(
        "--method",
        choices=METHODS,
        default=DEFAULT_METHOD,
        help=f"fit (default {DEFAULT_METHOD}; see the README)",
    )
    ide.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        help="filter pole lambda [rad/s] (default min(0.5 / sampling period, 5))",
    )
    ide.add_argument(
        "--fraction",
        type=float,
        help="use this fraction of the log only, from --start (default: the rest)",
    )
    ide.add_argument(
        "--start", type=float, default=0.0, help="skip this fraction of the log first (default 0)"
    )
    ide.add_argument(
        "--delay",
        choices=("auto", "none"),
        default="auto",
        help="per-channel input delay: estimated (default) or none",
    )
    ide.add_argument(
        "--max-delay",
        type=float,
        default=DEFAULT_MAX_DELAY,
        help=f"largest delay considered [s] (default {DEFAULT_MAX_DELAY})",
    )
    ide.add_argument(
        "--loss",
        choices=("huber", "linear"),
        default="huber",
        help="robust Huber loss against outliers (default) or plain least squares",
    )
    ide.add_argument(
        "--keep-first-sample",
        action="store_true",
        help="do not drop a placeholder first sample of zeros",
    )
    ide.add_argument("--out", metavar="PARAMS.toml", default="out/identify/params.toml")
    _quiet_option(ide)
    ide.set_defaults(run=cmd_identify)

    exc = sub.add_parser(
        "excite", help="excite the simulated plant and record a log for identification"
    )
    exc.add_argument("--robot", metavar="FILE")
    exc.add_argument("--kind", choices=("ident", "smooth", "steps"), default="ident")
    exc.add_argument("--duration", type=float, default=120.0)
    exc.add_argument("--dt", type=float, default=0.1, help="sampling = command period [s]")
    exc.add_argument("--seed", type=int, default=0)
    exc.add_argument(
        "--noise", action="store_true", help="sensor noise and joint-rate quantisation"
    )
    exc.add_argument(
        "--params", metavar="FILE", help="plant parameters (default: the description's)"
    )
    exc.add_argument("--out", metavar="LOG.csv", required=True)
    exc.set_defaults(run=cmd_excite)

    val = sub.add_parser(
        "validate", help="drive the identified model with a log's commands; fit per channel"
    )
    val.add_argument("params", metavar="PARAMS.toml")
    val.add_argument("log", metavar="LOG.csv", nargs="+", help="one or more logs")
    val.add_argument("--robot", metavar="FILE")
    val.add_argument(
        "--start", type=float, default=0.0, help="validate from this fraction of each log on"
    )
    val.add_argument("--stop", type=float, default=1.0, help="... up to this fraction (default 1)")
    val.add_argument("--out", metavar="DIR", default="out/validate")
    val.set_defaults(run=cmd_validate)

    exp = sub.add_parser(
        "experiments",
        help="the paper's section 7: every scenario, both backends, ideal and realistic",
    )
    exp.add_argument("--out", metavar="DIR", default="out/experiments")
    exp.add_argument(
        "--scenario", action="append", metavar="NAME", help="only these scenarios (repeatable)"
    )
    exp.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    exp.add_argument(
        "--resume",
        action="store_true",
        help="skip runs done with the same settings hash (after an interruption)",
    )
    _quiet_option(exp)
    exp.set_defaults(run=cmd_experiments)
    return top


OUT_OF_MEMORY = (
    "out of memory; files being written were left as they were. A robot's derivation grows with "
    "angles close to but not exactly multiples of pi/2 (import the URDF with snapping, or with a "
    "wider --angle-tolerance, as its warnings propose) and with its joints"
)


def main(argv=None) -> int:
    import os
    import signal
    import warnings

    args = parser().parse_args(argv)
    progress.silence(getattr(args, "quiet", False))
    if argv is None:  # the command line (not a test calling main): SIGTERM unwinds like Ctrl-C,
        # so every atomic write in progress removes its temporary file
        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            status = args.run(args)
        except AmgenInputError as exc:
            print(f"amgen: error: {exc}", file=sys.stderr)
            status = exc.exit_code
        except KeyboardInterrupt:
            print("amgen: interrupted; files being written were left as they were", file=sys.stderr)
            status = 130
        except MemoryError:  # what the limits did not foresee (tiago_pro's unsnapped 3.14s)
            print(f"amgen: error: {OUT_OF_MEMORY}", file=sys.stderr)
            status = 2
        except BrokenPipeError:  # `amgen eval ... | head`: the reader left
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            status = 141
    _explain_warnings(caught)
    return status


def _explain_warnings(caught) -> None:
    """A library warning never reaches the terminal raw: one note per distinct warning, saying
    where it came from (a warning here is a bug to report: the input checks should prevent it)."""
    seen = set()
    for w in caught:
        key = (w.category.__name__, str(w.message))
        if key in seen:
            continue
        seen.add(key)
        print(
            f"amgen: note: a library warned ({key[0]}: {key[1]}, {Path(w.filename).name}:"
            f"{w.lineno}); the outputs were checked finite, please report this input",
            file=sys.stderr,
        )


if __name__ == "__main__":
    sys.exit(main())
