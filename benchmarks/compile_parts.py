"""Compile time, compiler memory and speed of a large generated C function, whole and in parts.

Run from the project root::

    python benchmarks/compile_parts.py --robot ARM.toml [--function regressor] [--flags "-O2"]
        [--compiler gcc] [--calls 200] [--timeout 900] [--no-whole]
        [--split-ops N] [--part-ops N ...]

Derives the robot once, renders its C twice from the same IR: every function whole (as amgen
did before ``amgen/codegen/parts.py``) and as ``amgen generate`` writes it (the functions above
``parts.SPLIT_OPS`` operations in parts). Compiles each file alone (``-c``, the flags given plus
``-std=c99 -ffp-contract=off``), reporting the compiler's wall time and peak memory (its
processes' resident sizes, sampled: ``scaling.measured_run``), then links
each with a harness calling ``--function`` (default: the largest) on changing states, best of 5
runs of ``--calls`` calls, and checks that they give the same outputs to the last bit.
``--part-ops`` (repeatable) renders one file per budget of a part instead of the default one,
``--split-ops`` sets the size above which a function is cut (both for trying other values).
A bundled robot is too small to be cut: use an imported arm (``benchmarks/urdf_arms.py``).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from amgen.derive import derive_model

from amgen import resources
from amgen.codegen import parts
from amgen.codegen.emit import render_robot
from amgen.codegen.ir import model_ir
from amgen.codegen.printers import Spellings
from amgen.codegen.templating import environment
from amgen.model.description import load_description

sys.path.insert(0, str(Path(__file__).parent))

from scaling import measured_run  # noqa: E402

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <stdio.h>
#include <time.h>
#include "%(prefix)s.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

%(outputs)s

int main(void)
{
    %(prefix)s_params p = %(PREFIX)s_DEFAULT_PARAMS;
    %(prefix)s_prepared pp;
    am_real in[%(inputs)d][%(PREFIX)s_NQ];
    double best = 1e30, check = 0.0;
    int r, s, i, j;
    if (%(prefix)s_prepare(&p, &pp) != AM_OK) {
        return 1;
    }
    for (r = 0; r < 5; ++r) {
        double start = now(), elapsed;
        for (s = 0; s < %(calls)d; ++s) {
            for (j = 0; j < %(inputs)d; ++j) {
                for (i = 0; i < %(PREFIX)s_NQ; ++i) {
                    in[j][i] = 0.01 * (double)(s + i) - 0.02 * (double)(j * i);
                }
            }
            %(prefix)s_%(function)s(%(arguments)s&pp, %(output_names)s);
            check += %(first)s[0];
        }
        elapsed = (now() - start) / %(calls)d;
        best = elapsed < best ? elapsed : best;
    }
    printf("%%.3f %%.17g\n", best * 1e6, check);
    %(dump)s
    return 0;
}
"""


def _harness(prefix: str, fn, calls: int) -> str:
    outputs = [(o.name, o.rows * o.cols) for o in fn.outputs]
    dump = " ".join(
        f'for (i = 0; i < {size}; ++i) printf("%a\\n", {name}[i]);' for name, size in outputs
    )
    return HARNESS % dict(
        prefix=prefix,
        PREFIX=prefix.upper(),
        function=fn.spec.name,
        inputs=max(len(fn.spec.inputs), 1),
        calls=calls,
        outputs="\n".join(f"static am_real {name}[{size}];" for name, size in outputs),
        arguments="".join(f"in[{j}], " for j in range(len(fn.spec.inputs))),
        output_names=", ".join(name for name, _ in outputs),
        first=outputs[0][0],
        dump=dump,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", required=True, help="a description file (TOML)")
    ap.add_argument("--function", help="the function to time (default: the largest)")
    ap.add_argument("--compiler", default="gcc")
    ap.add_argument("--flags", default="-O2")
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--timeout", type=float, default=900.0, help="for each compiler run [s]")
    ap.add_argument("--no-whole", action="store_true", help="only the file(s) in parts")
    ap.add_argument("--split-ops", type=int, default=parts.SPLIT_OPS)
    ap.add_argument("--part-ops", type=int, action="append")
    args = ap.parse_args(argv)

    desc = load_description(args.robot)
    start = time.perf_counter()
    ir = model_ir(derive_model(desc))
    print(f"derived and CSE'd in {time.perf_counter() - start:.1f} s", flush=True)
    fn = max(ir.functions, key=lambda f: f.op_total)
    if args.function:
        fn = next(f for f in ir.functions if f.spec.name == args.function)
    prefix = f"am_{desc.name}"
    print(f"{fn.spec.name}: {fn.op_total} operations, {len(fn.temporaries)} temporaries")
    variants = {} if args.no_whole else {"whole": (float("inf"), parts.PART_OPS)}
    for budget in args.part_ops or [parts.PART_OPS]:
        variants[f"parts of <= {budget} ops"] = (args.split_ops, budget)
    flags = ["-std=c99", "-ffp-contract=off", *args.flags.split()]
    rows, dumps = [], {}
    with tempfile.TemporaryDirectory(prefix="amgen-parts-") as tmp:
        for v, (label, (split_ops, part_ops)) in enumerate(variants.items()):
            parts.SPLIT_OPS, parts.PART_OPS = split_ops, part_ops  # read by parts.layout
            layout = parts.layout(fn)
            if layout:
                label += f" ({len(layout.parts)} parts, {layout.slots} slots)"
            work = Path(tmp) / str(v)
            work.mkdir()
            files = render_robot(ir, environment(), Spellings())
            for name in (f"{prefix}.c", f"{prefix}.h"):
                (work / name).write_text(files[f"c/{name}"], encoding="utf-8")
            shutil.copy(resources.c_runtime() / "am_common.h", work)
            (work / "harness.c").write_text(_harness(prefix, fn, args.calls), encoding="utf-8")
            compile_c = [args.compiler, *flags, "-c", str(work / f"{prefix}.c")]
            try:
                compiled = measured_run([*compile_c, "-o", str(work / "m.o")], args.timeout)
            except TimeoutError:
                rows.append((label, f"> {args.timeout:.0f}", "-", "-"))
                continue
            subprocess.run(
                [args.compiler, *flags, f"-I{work}", str(work / "harness.c"), str(work / "m.o")]
                + ["-o", str(work / "harness"), "-lm"],
                check=True,
            )
            out = subprocess.run(
                [str(work / "harness")], capture_output=True, text=True, check=True
            ).stdout.split("\n", 1)
            dumps[label] = out[1]
            rows.append((label, f"{compiled[0]:.1f}", f"{compiled[2]:.0f}", out[0].split()[0]))
    print(f"\n{args.compiler} {' '.join(flags)}, {desc.name}.c; {fn.spec.name}, {args.calls} calls")
    print("| C file | compile [s] | compiler peak [MB] | us per call (best of 5) |")
    print("|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    if len(dumps) > 1:
        same = len(set(dumps.values())) == 1
        print(f"\noutputs of the last call equal to the last bit: {'yes' if same else 'NO'}")
        return 0 if same else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
