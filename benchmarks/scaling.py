"""Cost growth with the robot's size: chain arms of 2..7 joints through ``amgen generate``.

Run from the project root::

    python benchmarks/scaling.py [--joints 2 3 4 5 6 7] [--axes zyyxyzy] [--workdir DIR]
        [--timeout S]

The chain descriptions are written by this script (:func:`chain_description`) into a temporary
directory (or ``--workdir``, to keep them): a platform with mass and yaw inertia and an arm of
``N`` joints whose axes cycle z, y, y, x, y, z, y (issue #11's arms; ``--axes`` another cycle),
each link a point mass half-way along it and an inertia about its own joint axis (the paper
robot's kind of description, only longer). Every link hangs along -z, so a joint about z spins
the masses on its own axis: the 6-joint arm's 6th joint moves no mass, and the 6-joint arm costs
about what the 5-joint one does. ``--axes yx`` (y, x alternating, each joint moving every mass
below it) gives arms with no such joint. Per arm, in one run:

* **derive + generate [s]**: the wall time of ``amgen generate --robot chainN.toml --out DIR`` in a
  fresh process (interpreter start and imports included), ``time.perf_counter``, and its CPU time
  (user + system, ``os.wait4``): on a shared machine the wall time includes the waiting;
* **fused_terms ops**: the operation count that the generated C states for
  ``am_chainN_fused_terms`` (the rule of ``amgen.codegen.ir.OP_COUNT_RULE``; prepared
  parameters excluded, as the generated code computes them once per parameter set);
* **CasADi ops**: CasADi's SX Function of the same six outputs built from the energies by AD
  (``amgen.checks.casadi_model.CasadiModel``, ``cse=True``), counted as its arithmetic
  instructions: every instruction except inputs, outputs, constants, copies and negations (a
  negation is free in amgen's rule too);
* **peak memory [MB]**: the largest resident memory of that ``amgen generate`` process and its
  workers together, sampled every 50 ms (:func:`timed_generate`; pages shared after a fork
  counted in each process, so an upper bound); **in use**: the same with each shared page
  divided among the processes that share it (Pss), the memory the tree takes.

Timings are of this machine at the time of the run (say how loaded it was when you quote them);
nothing here is asserted.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from amgen import memory

JOINTS = (2, 3, 4, 5, 6, 7)
AXES = "zyyxyzy"  # issue #11's cycle
UNIT_AXES = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}


def chain_description(joints: int, axes: str = AXES) -> str:
    """The TOML description of a chain arm with ``joints`` joints, their axes cycling ``axes``
    (letters x, y, z)."""
    n = 4 + joints
    cycle = ", ".join(axes)
    lines = [
        f"# A chain arm of {joints} joints for benchmarks/scaling.py (written by the script).",
        "[robot]",
        f'name = "chain{joints}"',
        f'summary = "a {joints}-joint chain arm (axes {cycle} cycling)"',
        "",
        "[parameters]",
        'm_u = { value = 4.0, unit = "kg", doc = "platform mass" }',
        'I_u = { value = 0.1, unit = "kg m^2", doc = "platform yaw inertia" }',
        'l0 = { value = 0.1, unit = "m", doc = "mount below the platform" }',
        'g0 = { value = 9.81, unit = "m/s^2", doc = "gravity" }',
    ]
    for i in range(1, joints + 1):
        lines += [
            f'm{i} = {{ value = {0.3 / i:.3f}, unit = "kg", doc = "link {i} mass" }}',
            f'I{i} = {{ value = 0.001, unit = "kg m^2", doc = "link {i} axial inertia" }}',
            f'l{i} = {{ value = 0.2, unit = "m", doc = "link {i} length" }}',
        ]
    gains = {
        "Gp": [1e4] * 3 + [100.0] + [1e3] * joints,
        "Gb": [1e4] * 3 + [100.0] + [1e3] * joints,
        "Gd": [1.5e4, 1.5e4, 2.5e3, 15.0] + [100.0] * joints,
    }
    lines += [f"{name} = {{ value = {values} }}" for name, values in gains.items()]
    assert all(len(v) == n for v in gains.values())
    lines += [
        "",
        "[base]",
        'mass = "m_u"',
        'yaw_inertia = "I_u"',
        'gravity = "g0"',
        "",
        "[arm]",
        'mount = [0, 0, "-l0"]',
    ]
    for i in range(1, joints + 1):
        axis = UNIT_AXES[axes[(i - 1) % len(axes)]]
        lines += ["", "[[arm.joint]]", f'name = "q{i}"', f"axis = {axis}"]
        if i < joints:
            lines.append(f'next = [0, 0, "-l{i}"]')
        lines += [f'mass = "m{i}"', f'mass_offset = [0, 0, "-0.5*l{i}"]', f'inertia = "I{i}"']
    lines += ["", "[end_effector]", f'offset = [0, 0, "-l{joints}"]', "orientation = { psi = 1 }"]
    return "\n".join(lines) + "\n"


def amgen_command() -> list[str]:
    """The ``amgen`` command of this interpreter's environment."""
    return [sys.executable, "-c", "import sys; from amgen.cli import main; sys.exit(main())"]


def _tree_memory_kib(pid: int) -> tuple[int, int]:
    """The resident memory of ``pid`` and its descendants, KiB: the sum of each process's
    resident size, which counts the pages shared after a fork once per process (an upper bound
    of the memory in use), and the sum of their PSS (each shared page divided among its sharers,
    so the memory in use; :mod:`amgen.memory`, Linux). (0, 0) for a process that has exited."""
    pids = memory.tree(pid)
    return sum(map(memory.resident, pids)) // 1024, sum(map(memory.proportional, pids)) // 1024


def timed_generate(
    description: Path, out: Path, timeout: float
) -> tuple[float, float, float, float]:
    """``amgen generate --robot description --out out`` in a fresh process, measured by
    :func:`measured_run`."""
    command = [*amgen_command(), "generate", "--robot", str(description), "--out", str(out)]
    try:
        return measured_run(command, timeout)
    except TimeoutError:
        raise TimeoutError(f"{description.name}: more than {timeout:.0f} s") from None
    except RuntimeError as error:
        raise RuntimeError(f"amgen generate failed for {description.name} ({error})") from None


def measured_run(command: list[str], timeout: float) -> tuple[float, float, float, float]:
    """Run ``command`` (stdout discarded): (wall seconds, CPU seconds of it and its children,
    peak MB of its process tree as the sum of the resident sizes and as the sum of the
    proportional sizes, sampled every 50 ms: :func:`_tree_memory_kib`). TimeoutError after
    ``timeout`` seconds (the process killed), RuntimeError with the exit code if it fails.

    Not ``ru_maxrss``: Linux carries a process's peak across ``exec`` from the process that
    started it, so a child of a large benchmark process would report that process's size."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    deadline, peak, proportional = t0 + timeout, 0, 0
    while True:
        rss, pss = _tree_memory_kib(proc.pid)
        peak, proportional = max(peak, rss), max(proportional, pss)
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() > deadline:
            proc.kill()
            os.wait4(proc.pid, 0)
            raise TimeoutError(f"more than {timeout:.0f} s")
        time.sleep(0.05)
    seconds = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"exit code {os.waitstatus_to_exitcode(status)}")
    cpu = usage.ru_utime + usage.ru_stime
    return seconds, cpu, peak / 1024, proportional / 1024


def stated_ops(out: Path, robot: str, function: str = "fused_terms") -> int:
    """The op count the generated C states for ``am_<robot>_<function>``."""
    text = (out / "c" / f"am_{robot}.c").read_text(encoding="utf-8")
    # a function in parts (amgen/codegen/parts.py) says so on a second line of its comment
    m = re.search(
        rf"(\d+) operations[^\n]*(?:\n \* In \d+ parts[^\n]*)?\*/\nvoid am_{robot}_{function}\(",
        text,
    )
    return int(m.group(1))


def casadi_ops(description: Path) -> int:
    """Arithmetic instructions of CasADi's fused_terms (AD from the energies, ``cse=True``)."""
    import casadi as ca

    from amgen.checks.casadi_model import CasadiModel
    from amgen.model.description import load_description

    f = CasadiModel(load_description(description)).functions()["fused_terms"]
    free = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN, ca.OP_NEG}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in free)


def scaling_rows(joints, workdir: Path, timeout: float, axes: str = AXES) -> list[dict]:
    rows = []
    for count in joints:
        description = workdir / f"chain{count}.toml"
        description.write_text(chain_description(count, axes), encoding="utf-8")
        out = workdir / f"chain{count}-generated"
        try:
            seconds, cpu, peak, proportional = timed_generate(description, out, timeout)
            ops = stated_ops(out, f"chain{count}")
        except TimeoutError:
            seconds, cpu, peak, proportional, ops = None, None, None, None, None
        rows.append(
            dict(
                joints=count,
                n=4 + count,
                seconds=seconds,
                cpu=cpu,
                fused_ops=ops,
                casadi_ops=casadi_ops(description),
                peak_mb=peak,
                peak_pss_mb=proportional,
            )
        )
        print(f"scaling: {rows[-1]}", file=sys.stderr, flush=True)
    return rows


def _cell(value, fmt: str) -> str:
    return "timeout" if value is None else format(value, fmt)


def markdown_table(rows) -> str:
    head = "| arm joints (n) | " + " | ".join(f"{r['joints']} ({r['n']})" for r in rows) + " |"
    lines = [head, "|" + "---|" * (len(rows) + 1)]
    for label, key, fmt in (
        ("derive + generate [s]", "seconds", ".1f"),
        ("of which CPU [s]", "cpu", ".1f"),
        ("`fused_terms` ops", "fused_ops", "d"),
        ("CasADi from the energies (AD), same outputs, ops", "casadi_ops", "d"),
        ("peak memory [MB]", "peak_mb", ".0f"),
        ("of which in use (proportional) [MB]", "peak_pss_mb", ".0f"),
    ):
        lines.append(f"| {label} | " + " | ".join(_cell(r[key], fmt) for r in rows) + " |")
    return "\n".join(lines)


def scaling_table(
    joints=JOINTS, workdir: str | None = None, timeout: float = 900.0, axes: str = AXES
) -> str:
    """The table of one run, with its heading (descriptions written into ``workdir`` or a
    temporary directory)."""
    with tempfile.TemporaryDirectory(prefix="amgen-scaling-") as tmp:
        path = Path(workdir or tmp)
        path.mkdir(parents=True, exist_ok=True)
        rows = scaling_rows(joints, path, timeout, axes)
    return (
        f"Chain arms (point masses, axial inertias, axes {', '.join(axes)} cycling), "
        "`amgen generate --robot chainN.toml --out DIR`, one fresh process each:\n\n"
        + markdown_table(rows)
    )


def _axes(text: str) -> str:
    if not text or set(text) - set(UNIT_AXES):
        raise argparse.ArgumentTypeError(f"axes are letters x, y, z (such as {AXES}), not {text!r}")
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--joints", type=int, nargs="+", default=list(JOINTS))
    ap.add_argument(
        "--axes",
        type=_axes,
        default=AXES,
        help=f"the joint axes' cycle, letters x, y, z (default {AXES}: issue #11's arms)",
    )
    ap.add_argument("--workdir", help="keep the descriptions and trees here (default: temp dir)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per arm (default 900)")
    args = ap.parse_args(argv)
    print(scaling_table(args.joints, args.workdir, args.timeout, args.axes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
