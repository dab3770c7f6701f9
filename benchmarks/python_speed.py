"""Speed of the generated Python (issue #11): the step-by-step closed loop of
``amgen simulate --backend python`` and the batch evaluation of every generated function.

Run from the project root::

    python benchmarks/python_speed.py [--scenario paper-trajectory] [--steps 1000] [--repeats 5]
        [--batch 10000] [--baseline main]

What is measured (CPU time of the process, ``time.process_time``: on a shared machine the wall
time also counts the time other jobs hold the cores; median and best of ``--repeats``):

1. the closed loop: ``--steps`` control steps of the scenario (ideal setting, compensation on),
   the loop of ``amgen simulate --backend python`` (reference, controllers, plant with its RK4
   substeps, the log rows) without the start-up (imports, parameters, the summary);
2. batches: for every generated function of a state, ``--batch`` random states evaluated one call
   per state (inputs of shape (n,)) and in one call (inputs of shape (N, n)); ns per state and
   the speed-up, with the largest difference between the two (0: bit-identical). The batch call
   is timed twice: once right after the per-state calls (its first touch of fresh memory: the
   kernel zeroes the pages of its outputs and temporaries, e.g. 3.9 MB for a batch of 7 x 7
   matrices), and repeated, as the median of the next 3 calls (as in a loop over batches; they
   may reuse the pages that earlier calls freed, but glibc's malloc gives large blocks back to
   the kernel, so some of them fault again). A second table counts the page
   faults of those calls (``ru_minflt``), the pages of the outputs' non-zero entries (what any
   first call must write into fresh memory) and what those cost at this host's price of a fresh
   page, against the time per state that a 20x speed-up allows; with the cost of ``np.sin``
   per element (numpy's float64 sine and cosine call libm element by element here).

``--baseline REF``: the same with the generated Python of git revision REF (its
``generated/python/am_<robot>*.py``, run by this checkout's loop), timed in the same run,
interleaved repeat by repeat with this checkout's. The loop of a revision whose generated
controllers lack an entry point that this checkout's loop calls is not timed (it says so).

Timings are printed, never asserted; on a shared machine they vary by tens of percent.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import dis
import importlib.util
import mmap
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from revisions import file_at  # benchmarks/revisions.py, beside this script


def load_modules(directory: Path, robot: str) -> dict:
    """The generated modules ``am_<robot>`` and ``am_<robot>_control`` of ``directory``, imported
    beside whatever is already loaded under those names (which is put back afterwards)."""
    names = [f"am_{robot}", f"am_{robot}_control"]
    saved = {name: sys.modules.pop(name, None) for name in names}
    try:
        modules = {}
        for name in names:
            spec = importlib.util.spec_from_file_location(name, directory / f"{name}.py")
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module  # the control module imports the model by name
            spec.loader.exec_module(module)
            modules[name.removeprefix(f"am_{robot}").lstrip("_") or "model"] = module
        return modules
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module


def baseline_directory(ref: str, robot: str, into: Path) -> Path:
    for name in (f"am_{robot}.py", f"am_{robot}_control.py"):
        (into / name).write_text(file_at(ref, f"generated/python/{name}"))
    return into


def _step_loop(modules: dict, scenario, desc, steps: int):
    """``() -> None``: the Python closed loop over ``steps`` control instants of the scenario (the
    loop of ``amgen simulate --backend python``, steps - 1 plant steps) with these generated
    modules, everything it needs (reference code, parameters, sequences) made beforehand."""
    from amgen.control import simulate as sim
    from amgen.model.parameters import resolve_parameters
    from amgen.runtime.delay import DelayLine

    plant = resolve_parameters(desc, None)
    loop = sim.PythonLoop(desc, scenario, plant, plant)
    loop.model, loop.control = modules["model"], modules["control"]
    loop.plant_pp = loop.ctrl_pp = loop.model.prepare(plant)
    loop.state = loop.control.CompensationState()
    sequences = sim._sequences(sim.Disturbances(), steps, desc.n, scenario.T0)
    line = DelayLine([0.0] * desc.n, scenario.T0, scenario.substeps)
    sim.reference_module(scenario, desc)  # rendered and imported before the clock starts
    return lambda: sim._step_loop(loop, scenario, desc, line, 0.0, False, sequences)


def loop_seconds(modules: dict, scenario, desc) -> float:
    """CPU time of the Python closed loop over the scenario, with these generated modules."""
    run = _step_loop(modules, scenario, desc, int(round(scenario.duration / scenario.T0)) + 1)
    c0 = time.process_time()
    run()
    return time.process_time() - c0


def _bytecodes(run, files: set) -> collections.Counter:
    """(function, opcode name) -> how many times ``run()`` executes it in code of ``files``
    (``sys.settrace`` with opcode events: exact and the same on every machine)."""
    counts: collections.Counter = collections.Counter()

    def local(frame, event, arg):
        if event == "opcode":
            code = frame.f_code
            counts[code.co_name, dis.opname[code.co_code[frame.f_lasti]]] += 1
        return local

    def call(frame, event, arg):
        if frame.f_code.co_filename in files:
            frame.f_trace_opcodes = True
            return local
        return None

    sys.settrace(call)
    try:
        run()
    finally:
        sys.settrace(None)
    return counts


def step_bytecodes(modules: dict, scenario, desc) -> collections.Counter:
    """The bytecodes that the generated modules execute in one control step of the loop (the
    controllers, the plant's RK4 substeps and the loop's calls into them), by (function, opcode):
    a loop of three control instants less one of two. Adaptive integer specializations aside,
    each float operation of the generated code is one ``BINARY_OP``."""
    files = {modules["model"].__file__, modules["control"].__file__}
    three = _bytecodes(_step_loop(modules, scenario, desc, 3), files)
    two = _bytecodes(_step_loop(modules, scenario, desc, 2), files)
    three.subtract(two)
    return +three


def print_bytecodes(counts: dict) -> None:
    """The table of :func:`step_bytecodes` per tree: all bytecodes, the float operations, the
    subscripts, the calls, and the functions that execute the most."""
    print(
        "Bytecodes executed in the generated modules per control step (exact: the same on any "
        "machine with this Python):\n"
    )
    print(
        "| generated Python | bytecodes | BINARY_OP (float arithmetic) | BINARY_SUBSCR | CALL "
        "| the most, by function |\n|---|---|---|---|---|---|"
    )
    for label, c in counts.items():
        by_function: collections.Counter = collections.Counter()
        for (function, _), k in c.items():
            by_function[function] += k
        ops = {name: sum(k for (_, o), k in c.items() if o == name) for name in OPCODES}
        top = ", ".join(f"`{f}` {k:,}" for f, k in by_function.most_common(4))
        print(
            f"| {label} | {sum(c.values()):,} | {ops['BINARY_OP']:,} | "
            f"{ops['BINARY_SUBSCR']:,} | {ops['CALL']:,} | {top} |"
        )
    print()


OPCODES = ("BINARY_OP", "BINARY_SUBSCR", "CALL")


def _minor_faults() -> int:
    """Page faults of this process so far that the kernel served without I/O (a fresh page
    mapped and zeroed, or one already in memory mapped again)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


@dataclasses.dataclass
class BatchTiming:
    """CPU s per state: calling per state, one batch call right after the per-state calls, the
    batch call repeated (the median of the next 3); the page faults of the first and of that
    median call; the largest difference between the per-state and the batch outputs."""

    single: float
    first: float
    repeated: float
    first_faults: int
    repeated_faults: int
    diff: float


def batch_seconds(model, name: str, inputs: list, count: int) -> BatchTiming:
    fn, pp = getattr(model, name), model.prepare()
    rows = [[x[s] for x in inputs] for s in range(count)]
    c0 = time.process_time()
    single = [fn(*r, pp) for r in rows]
    c1 = time.process_time()
    f1, b1 = _minor_faults(), time.process_time()
    batched = fn(*inputs, pp)
    c2 = time.process_time()
    first_faults = _minor_faults() - f1
    again = []
    for _ in range(3):
        f3, c3 = _minor_faults(), time.process_time()
        fn(*inputs, pp)
        again.append((time.process_time() - c3, _minor_faults() - f3))
    if not isinstance(batched, tuple):
        single, batched = [(x,) for x in single], (batched,)
    diff = max(
        float(np.max(np.abs(np.stack([s[i] for s in single]) - b))) for i, b in enumerate(batched)
    )
    repeated, repeated_faults = sorted(again)[1]
    return BatchTiming(
        (c1 - c0) / count, (c2 - b1) / count, repeated / count, first_faults, repeated_faults, diff
    )


def written_pages(model, name: str, inputs: list) -> float:
    """4 KiB pages of a batch's outputs that hold non-zero entries: the memory a first call
    must write however it computes them (each entry is a contiguous row over the batch, and the
    rows of entries that are zero everywhere stay untouched, see ``_batch_output``)."""
    outputs = getattr(model, name)(*inputs, model.prepare())
    if not isinstance(outputs, tuple):
        outputs = (outputs,)
    size = 0
    for out in outputs:
        rows = np.moveaxis(out, 0, -1).reshape(-1, out.shape[0])  # entry by entry
        size += np.count_nonzero(np.any(rows != 0, axis=1)) * out.shape[0] * out.itemsize
    return size / 4096


def page_microseconds(megabytes: int = 1, repeats: int = 5) -> tuple[float, float]:
    """(us per 4 KiB page to fill a fresh anonymous mapping of ``megabytes`` through numpy, us per
    page to fill it again), the best of ``repeats``: what a batch's first touch of new memory for
    its outputs and temporaries costs per page here, against memory already mapped. (A fresh
    ``mmap`` each time: numpy's freed arrays may come back from the C heap, already mapped.)"""
    size = megabytes * 2**20
    fresh, again = [], []
    for _ in range(repeats):
        with mmap.mmap(-1, size) as memory:
            a = np.frombuffer(memory, dtype=np.float64)
            t0 = time.perf_counter()
            a.fill(1.0)
            t1 = time.perf_counter()
            a.fill(2.0)
            t2 = time.perf_counter()
            del a
        fresh.append(t1 - t0)
        again.append(t2 - t1)
    pages = size / 4096
    return min(fresh) * 1e6 / pages, min(again) * 1e6 / pages


def print_fresh_memory(label: str, memory: list, fresh: float, count: int) -> None:
    """The second batch table (see the module's docstring): ``memory`` holds (function, faults of
    the first call, of the repeated one, pages of the non-zero outputs, the 20x budget in ns per
    state); ``fresh`` is the us per fresh page of :func:`page_microseconds`."""
    x = np.random.default_rng(1).uniform(-np.pi, np.pi, count)
    sine = []
    for _ in range(7):
        c0 = time.process_time()
        np.sin(x)
        sine.append(time.process_time() - c0)
    print(f"np.sin: {statistics.median(sine) * 1e9 / count:.1f} ns per element.")
    print(
        f"\nFresh memory of the batch calls ({label}; medians over the repeats): the page faults "
        "of the first and of the median repeated call, the pages that the non-zero outputs need "
        f"at least (written by any first call), what those cost at {fresh:.2f} us a page, and "
        "the time per state that a 20x speed-up allows:\n"
    )
    print(
        "| function | faults, first call | faults, repeated | pages of the outputs "
        "| their faults [ns per state] | 20x budget [ns per state] |\n"
        "|---|---|---|---|---|---|"
    )
    for name, first, repeated, pages, budget in memory:
        floor = pages * fresh * 1e3 / count
        print(
            f"| {name} | {first:,.0f} | {repeated:,.0f} | {pages:,.0f} | {floor:,.0f} "
            f"| {budget:,.0f} |"
        )


def _stats(values) -> str:
    return f"{statistics.median(values):,.0f} (best {min(values):,.0f})"


def main(argv=None) -> int:
    from amgen.codegen.manifest import FUNCTIONS
    from amgen.control.scenario import load_scenario
    from amgen.model.description import load_description
    from amgen.runtime import loader

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-trajectory")
    ap.add_argument("--steps", type=int, default=1000, help="control steps of the loop timing")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=10_000, help="states in the batch timing")
    ap.add_argument("--baseline", metavar="REF", help="also time the generated Python of REF")
    ap.add_argument("--no-loop", action="store_true", help="skip the closed-loop timing")
    ap.add_argument("--no-batch", action="store_true", help="skip the batch timing")
    args = ap.parse_args(argv)

    base = load_scenario(args.scenario)
    scenario = dataclasses.replace(base, duration=args.steps * base.T0)  # steps + 1 instants
    desc = load_description(scenario.robot)
    here = loader.generated_tree(desc) / "python"
    trees = {"this checkout": load_modules(here, desc.name)}
    with tempfile.TemporaryDirectory(prefix="amgen-speed-") as tmp:
        if args.baseline:
            directory = baseline_directory(args.baseline, desc.name, Path(tmp))
            trees[args.baseline] = load_modules(directory, desc.name)

        print(f"## generated Python: robot `{desc.name}`\n")
        print(
            f"Python {sys.version.split()[0]}, numpy {np.__version__}; CPU time "
            f"(time.process_time), median (best) of {args.repeats}, interleaved.\n"
        )
        if not args.no_loop:
            seconds = {label: [] for label in trees}
            for _ in range(args.repeats):
                for label in list(seconds):
                    try:
                        seconds[label].append(loop_seconds(trees[label], scenario, desc))
                    except AttributeError as error:
                        if label == "this checkout":
                            raise
                        # a revision's controllers older than this checkout's loop
                        print(f"{label}: its loop is not timed, this checkout's needs {error}\n")
                        del seconds[label]
            print(
                f"Closed loop, scenario `{args.scenario}`, {args.steps} control steps "
                f"(RK4 x {scenario.substeps} per step), ideal, compensation on:\n"
            )
            print("| generated Python | ms per 1000 steps | goal (issue #11) |\n|---|---|---|")
            for label, values in seconds.items():
                per_1000 = [v * 1e3 * 1000 / args.steps for v in values]
                print(f"| {label} | {_stats(per_1000)} | <= 500 ms |")
            print()
            print_bytecodes(
                {label: step_bytecodes(trees[label], scenario, desc) for label in seconds}
            )

        if not args.no_batch:
            rng = np.random.default_rng(0)
            arrays = {
                name: rng.uniform(-1.0, 1.0, (args.batch, desc.n))
                for name in {i for f in FUNCTIONS for i in f.inputs}
            }
            print(
                f"Batches: N = {args.batch:,} random states, one call per state against one call "
                "with arrays of shape (N, n), the first after the per-state calls and repeated "
                "(median of the next 3); ns per state:\n"
            )
            labels = list(trees)
            head = "| function | " + " | ".join(
                f"{lab}: per state | {lab}: batch | {lab}: speed-up | {lab}: batch, repeated "
                f"| {lab}: speed-up, repeated"
                for lab in labels
            )
            print(head + " | max abs diff |\n|---|" + "---|---|---|---|---|" * len(labels) + "---|")
            fresh, again = page_microseconds()
            memory = []  # this checkout's: (function, faults first / repeated, pages, 20x budget)
            for f in FUNCTIONS:
                if not f.inputs:
                    continue
                inputs = [arrays[i] for i in f.inputs]
                timings = {label: [] for label in labels}
                for _ in range(args.repeats):
                    for label in labels:
                        model = trees[label]["model"]
                        timings[label].append(batch_seconds(model, f.name, inputs, args.batch))
                cells = []
                for label in labels:
                    s, b, r = (
                        statistics.median(getattr(t, key) for t in timings[label]) * 1e9
                        for key in ("single", "first", "repeated")
                    )
                    cells.append(f"{s:,.0f} | {b:,.0f} | {s / b:.1f}x | {r:,.0f} | {s / r:.1f}x")
                diff = max(t.diff for ts in timings.values() for t in ts)
                print(f"| {f.name} | " + " | ".join(cells) + f" | {diff:.1e} |")
                ours = timings[labels[0]]
                memory.append(
                    (
                        f.name,
                        statistics.median(t.first_faults for t in ours),
                        statistics.median(t.repeated_faults for t in ours),
                        written_pages(trees[labels[0]]["model"], f.name, inputs),
                        statistics.median(t.single for t in ours) * 1e9 / 20,
                    )
                )
            print(
                f"\nMemory here: filling a fresh 1 MB array costs {fresh:.2f} us per 4 KiB page "
                f"(the kernel maps and zeroes it on first touch), filling it again {again:.2f} us."
            )
            print_fresh_memory(labels[0], memory, fresh, args.batch)
    return 0


if __name__ == "__main__":
    sys.exit(main())
