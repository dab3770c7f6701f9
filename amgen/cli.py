"""The ``amgen`` command line. Bad input: one ``error:`` line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .backends import BACKENDS
from .description import bundled_robots, load_description
from .errors import AmgenInputError

UPDATE_COMMAND = "amgen generate"


def _robots(specs):
    return [load_description(s) for s in (specs or bundled_robots())]


def cmd_generate(args) -> int:
    from .codegen.emit import GENERATED, diff_tree, generate_tree, write_tree

    if args.robot and args.out is None:
        raise AmgenInputError("--robot needs --out DIR: generated/ holds exactly the bundled robots "
                              f"({', '.join(bundled_robots())})")
    out = Path(args.out) if args.out else GENERATED
    descriptions = _robots(args.robot)
    files = generate_tree(descriptions)
    if args.check:
        diff = diff_tree(files, out)
        if diff:
            sys.stdout.write(diff)
            command = UPDATE_COMMAND + "".join(f" --robot {r}" for r in args.robot or []) + (f" --out {args.out}" if args.out else "")
            print(f"\n{out} is stale: run `{command}` to update it.", file=sys.stderr)
            return 1
        print(f"{out} is up to date ({len(files)} files).")
        return 0
    write_tree(files, out)
    print(f"wrote {len(files)} files to {out} ({', '.join(d.name for d in descriptions)})")
    return 0


def cmd_eval(args) -> int:
    from .evaluate import evaluate_request

    desc = load_description(args.robot)
    source = "<stdin>" if args.input == "-" else args.input
    try:
        text = sys.stdin.read() if args.input == "-" else Path(source).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise AmgenInputError(f"{source}: cannot read: {exc}") from None
    identified = _parameters(args.params, desc) if args.params else None
    result = evaluate_request(text, desc, args.backend, source, identified)
    if identified is not None:
        print("amgen: note: with identified parameters Mbar, Cbar and gbar are left out: identification "
              "determines M, C, g (theta = c(p) / Gp), not the absolute scale of the joint-space model",
              file=sys.stderr)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


def cmd_verify(args) -> int:
    from . import verify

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
    from .scenario import bundled_scenarios
    from .simulate import run_scenario, write_outputs

    if args.list:
        for name, summary in bundled_scenarios():
            print(f"{name:20} {summary}")
        return 0
    if not args.scenario or not args.backend:
        raise AmgenInputError("simulate needs SCENARIO and --backend (or --list)")
    run = run_scenario(args.scenario, args.robot, args.backend, args.compensation, args.disturbance, args.seed,
                       args.params)
    out = Path(args.out) if args.out else Path("out") / "simulate" / f"{run.scenario.name}-{args.backend}"
    write_outputs(run, out)
    s = run.summary
    print(f"{s['scenario']} ({s['backend']}, {s['setting']}, compensation {s['compensation']}): "
          f"RMSE position {s['rmse_position']:.4f} m, final position error {s['final_position_error']:.2e} m, "
          f"max final joint error {s['max_final_joint_error']:.2e} rad -> {out}/log.csv, summary.json")
    return 0


def cmd_experiments(args) -> int:
    from .experiments import run_experiments

    if args.workers < 1:
        raise AmgenInputError("--workers must be at least 1")
    out = Path(args.out)
    results = run_experiments(out, args.scenario, args.workers)
    print(f"{len(results['runs'])} runs; C/Python agreement {results['backend_agreement']['ideal']:.1e} (ideal) "
          f"-> {out / 'report.md'}, {out / 'results.json'}")
    return 0


def cmd_manipulability(args) -> int:
    import numpy as np

    from .manipulability import best_configurations, manipulability

    desc = load_description(args.robot)
    if args.starts < 1:
        raise AmgenInputError("--starts must be at least 1")
    joints = [j.name for j in desc.joints]
    print(f"robot {desc.name}: arm configurations of maximal manipulability w = sqrt(det(J J^T))")
    for q, w in best_configurations(desc, starts=args.starts, seed=args.seed):
        print(f"  w = {w:.5f}  at " + ", ".join(f"{n} = {v:+.4f}" for n, v in zip(joints, q)))
    if desc.name == "paper":
        q_table4 = np.array([0.0, -np.pi / 3, 3 * np.pi / 4])
        print(f"  (the paper's q_d of Table 4: w = {manipulability(desc, q_table4):.5f})")
    return 0


def cmd_identify(args) -> int:
    from .excitation import fit_baseline
    from .identify import identify, physical_parameters, read_log, write_parameters

    desc = load_description(args.robot)
    log = read_log(args.log, desc.n)
    if not 0 < args.fraction <= 1:
        raise AmgenInputError("--fraction must be in (0, 1]")
    log = log.slice(0, int(round(args.fraction * len(log.t))))
    if args.lam is not None and not args.lam > 0:
        raise AmgenInputError("--lambda must be > 0")
    result = identify(desc, log, args.method, args.lam)
    values, mismatch = physical_parameters(desc, result)
    out = Path(args.out)
    write_parameters(out, desc, result, log.path, values, mismatch, fit_baseline(log))
    print(f"{desc.name}: {len(result.theta)} base parameters ({int(result.identified.sum())} identified) from "
          f"{result.samples} samples, {args.method}, lambda {result.lam:.3g} rad/s, {result.seconds:.3f} s")
    for note in result.notes:
        print(f"  note: {note}")
    print("  condition numbers (column-scaled): " + ", ".join(f"{desc.velocities[i]} {c:.3g}" for i, c in result.condition.items()))
    print(f"  physical parameters reproduce theta to {mismatch:.2e} (mu_ref units) -> {out}, {out.with_suffix('.h')}")
    return 0


def cmd_excite(args) -> int:
    from .excitation import excitation, record, write_log
    from .parameters import resolve_parameters

    desc = load_description(args.robot)
    if not args.duration > 0 or not args.dt > 0:
        raise AmgenInputError("--duration and --dt must be > 0")
    values = _parameters(args.params, desc) if args.params else resolve_parameters(desc, None)
    t, mu_ref = excitation(desc.n, args.duration, args.dt, args.kind, args.seed)
    log = record(desc, t, mu_ref, values, noise=args.noise, seed=args.seed)
    write_log(log, Path(args.out))
    print(f"{args.kind} excitation, {len(t)} samples at {args.dt} s{' with sensor noise' if args.noise else ''} -> {args.out}")
    return 0


def cmd_validate(args) -> int:
    from .excitation import fit_percent, plot_validation, predict, simulate_baseline
    from .identify import read_log, read_parameter_file

    desc = load_description(args.robot)
    values = _parameters(args.params, desc)
    data = read_parameter_file(args.params)
    log = read_log(args.log, desc.n)
    if not 0 <= args.start < 1:
        raise AmgenInputError("--start must be in [0, 1)")
    log = log.slice(int(round(args.start * len(log.t))), len(log.t))
    theta_table = data.get("theta")
    theta = None
    if theta_table is not None:
        from . import build

        names = build.python_module(desc, f"am_{desc.name}").THETA_NAMES
        missing = [n for n in names if n not in theta_table]
        if missing:
            raise AmgenInputError(f"{args.params}: theta.{missing[0]}: missing (the file is not for robot {desc.name}?)")
        theta = [float(theta_table[n]) for n in names]
    model = predict(desc, values, log, theta)
    baseline = data.get("baseline")
    base = simulate_baseline(log, list(zip(baseline["a"], baseline["b"]))) if baseline else None
    fits = fit_percent(log.mu, model)
    base_fits = fit_percent(log.mu, base) if base is not None else [float("nan")] * desc.n
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"{'channel':10} {'model fit %':>12} {'baseline fit %':>15}")
    for name, a, b in zip(desc.velocities, fits, base_fits):
        print(f"{name:10} {a:12.1f} {b:15.1f}")
    report = {"log": log.path, "params": str(args.params), "channels": list(desc.velocities),
              "model_fit_percent": [float(v) for v in fits], "baseline_fit_percent": [float(v) for v in base_fits]}
    (out / "validation.json").write_text(json.dumps(report, indent=2) + "\n")
    plot_validation(out / "validation.png", desc, log, model, base if base is not None else model * float("nan"),
                    f"{desc.name}: validation on {Path(log.path).name}")
    print(f"-> {out / 'validation.json'}, {out / 'validation.png'}")
    return 0


def _parameters(path, desc):
    from .identify import load_parameter_file

    return load_parameter_file(path, desc)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="amgen", description="Symbolic code generation for aerial manipulators.")
    sub = top.add_subparsers(dest="command", required=True)

    gen = sub.add_parser("generate", help="derive the model and (re)write the generated code")
    gen.add_argument("--robot", action="append", metavar="FILE", help="a bundled name or a description file (repeatable; default: all bundled)")
    gen.add_argument("--out", metavar="DIR", help="output tree (default: generated/ for the bundled robots)")
    gen.add_argument("--check", action="store_true", help="change nothing; exit 1 with a diff if the tree is stale")
    gen.set_defaults(run=cmd_generate)

    ev = sub.add_parser("eval", help="evaluate the model at states given as JSON (prints JSON)")
    ev.add_argument("--robot", metavar="FILE", help="a bundled name or a description file (default: paper)")
    ev.add_argument("--backend", choices=BACKENDS, required=True)
    ev.add_argument("--input", metavar="IN.json", required=True, help="the request, or - for stdin")
    ev.add_argument("--params", metavar="PARAMS.toml", help="identified parameters (amgen identify); M, C, g only")
    ev.set_defaults(run=cmd_eval)

    ver = sub.add_parser("verify", help="cross-check the generated code; prints a table, exit 1 on failure")
    ver.add_argument("--robot", action="append", metavar="FILE", help="a bundled name or a description file (repeatable; default: all bundled)")
    ver.add_argument("--states", type=int, default=1000, help="random states per check (default 1000)")
    ver.add_argument("--seed", type=int, default=0)
    ver.set_defaults(run=cmd_verify)

    sim = sub.add_parser("simulate", help="run one closed-loop scenario; writes DIR/log.csv and DIR/summary.json")
    sim.add_argument("scenario", nargs="?", metavar="SCENARIO", help="a bundled scenario name or a scenario file")
    sim.add_argument("--list", action="store_true", help="print the bundled scenarios and exit")
    sim.add_argument("--robot", metavar="FILE", help="robot (default: the scenario's)")
    sim.add_argument("--backend", choices=("python", "c"))
    sim.add_argument("--compensation", default="on", help="on (default), off, or switch:T (on from T seconds)")
    sim.add_argument("--disturbance", metavar="WHAT", help="none (default), realistic, or a comma list of wind, noise, mismatch")
    sim.add_argument("--seed", type=int, default=1, help="seed of the disturbances (default 1)")
    sim.add_argument("--params", metavar="PARAMS.toml", help="plant (and controller) parameters, e.g. from amgen identify")
    sim.add_argument("--out", metavar="DIR", help="output directory (default out/simulate/<scenario>-<backend>)")
    sim.set_defaults(run=cmd_simulate)

    man = sub.add_parser("manipulability", help="arm configurations that maximize sqrt(det(J J^T)), for q_d")
    man.add_argument("--robot", metavar="FILE", help="a bundled name or a description file (default: paper)")
    man.add_argument("--starts", type=int, default=20, help="random starts of the local search (default 20)")
    man.add_argument("--seed", type=int, default=0)
    man.set_defaults(run=cmd_manipulability)

    ide = sub.add_parser("identify", help="identify the reference-velocity model from a log (eqs. 51-53)")
    ide.add_argument("log", metavar="LOG.csv", help="columns t, q0.., mu0.., mu_ref0.. (as amgen simulate/excite write)")
    ide.add_argument("--robot", metavar="FILE", help="a bundled name or a description file (default: paper)")
    ide.add_argument("--method", choices=("lsq", "quasi-newton"), default="lsq")
    ide.add_argument("--lambda", dest="lam", type=float, help="filter pole lambda [rad/s] (default 0.5 / sampling period)")
    ide.add_argument("--fraction", type=float, default=1.0, help="use the first part of the log only (hold out the rest)")
    ide.add_argument("--out", metavar="PARAMS.toml", default="out/identify/params.toml")
    ide.set_defaults(run=cmd_identify)

    exc = sub.add_parser("excite", help="excite the simulated plant and record a log for identification")
    exc.add_argument("--robot", metavar="FILE")
    exc.add_argument("--kind", choices=("ident", "smooth", "steps"), default="ident")
    exc.add_argument("--duration", type=float, default=120.0)
    exc.add_argument("--dt", type=float, default=0.1, help="sampling = command period [s]")
    exc.add_argument("--seed", type=int, default=0)
    exc.add_argument("--noise", action="store_true", help="sensor noise and joint-rate quantisation")
    exc.add_argument("--params", metavar="FILE", help="plant parameters (default: the description's)")
    exc.add_argument("--out", metavar="LOG.csv", required=True)
    exc.set_defaults(run=cmd_excite)

    val = sub.add_parser("validate", help="drive the identified model with a log's commands; fit per channel")
    val.add_argument("params", metavar="PARAMS.toml")
    val.add_argument("log", metavar="LOG.csv")
    val.add_argument("--robot", metavar="FILE")
    val.add_argument("--start", type=float, default=0.0, help="validate from this fraction of the log on")
    val.add_argument("--out", metavar="DIR", default="out/validate")
    val.set_defaults(run=cmd_validate)

    exp = sub.add_parser("experiments", help="the paper's section 7: every scenario, both backends, ideal and realistic")
    exp.add_argument("--out", metavar="DIR", default="out/experiments")
    exp.add_argument("--scenario", action="append", metavar="NAME", help="only these scenarios (repeatable)")
    exp.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    exp.set_defaults(run=cmd_experiments)
    return top


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except AmgenInputError as exc:
        print(f"amgen: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
