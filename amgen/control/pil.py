"""``amgen pil``: processor in the loop - the generated controller on an emulated Cortex-M.

The firmware tree of :mod:`amgen.firmware` is built with ``arm-none-eabi-gcc`` and run in
``qemu-system-arm`` (``mps2-an386``: Cortex-M4, ``mps2-an500``: Cortex-M7) with
``-icount shift=0`` (the virtual clock advances 1 ns per executed instruction: deterministic, and
SysTick then counts instructions, one tick per 40 at the boards' 25 MHz; calibrated by the firmware
with a loop of known length) and ``-semihosting-config enable=on,target=native``.

The link is ARM semihosting file I/O on two named pipes in a temporary directory (QEMU's working
directory): the host writes the measured state of each control instant to ``amgen-pil.in``, the
firmware answers with ``mu_ref`` (and xi, xi_d, mu_K, the saturation mask, the SysTick ticks of
the step) on ``amgen-pil.out``. The protocol is documented in the generated ``main.c``.

The host simulates the plant with the scenario's generated C built for the host in the target's
precision (``am_<sid>_world_step``, the same code ``amgen simulate --backend c`` runs), so the PIL
log equals ``amgen simulate --backend c --precision <the target's>`` wherever the two math
libraries (glibc on the host, newlib on the target) round alike; see :func:`compare_logs`.
"""

from __future__ import annotations

import ctypes
import os
import select
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from amgen import atomic, progress
from amgen.control.firmware import (
    HOLD_SECONDS,
    PIPE_IN,
    PIPE_OUT,
    REPEAT,
    TARGETS,
    analyse,
    build_firmware,
    check_target,
    write_firmware,
)
from amgen.control.refcode import scenario_id
from amgen.control.scenario import Scenario
from amgen.control.simulate import (
    CLoopLibrary,
    Disturbances,
    Run,
    _sequences,
    controller_parameters,
    parse_compensation,
    run_columns,
    saturated_instants,
    summarize,
    write_outputs,
)
from amgen.errors import AmgenInputError
from amgen.model.description import RobotDescription
from amgen.model.parameters import resolve_parameters

MAGIC = 0x414D4731
TIMEOUT = 120.0  # seconds without an answer from the emulator
MEASURED = ("fused_terms", "kinematic_control", "dynamic_compensation", "control_step", "reference")


class _Link:
    """The host end of the two pipes, with a timeout and a check that QEMU is still running."""

    def __init__(self, directory: Path, process: subprocess.Popen):
        self.process = process
        deadline = time.monotonic() + TIMEOUT
        self.out = os.open(directory / PIPE_OUT, os.O_RDONLY | os.O_NONBLOCK)
        while True:  # the write end opens once the firmware has opened its read end
            try:
                self.inp = os.open(directory / PIPE_IN, os.O_WRONLY | os.O_NONBLOCK)
                break
            except OSError:
                self._alive(deadline)
                time.sleep(0.01)
        os.set_blocking(self.inp, True)

    def _alive(self, deadline):
        if self.process.poll() is not None:
            pipe = self.process.stderr
            stderr = pipe.read().decode(errors="replace") if pipe else ""
            status = self.process.returncode
            raise RuntimeError(f"qemu-system-arm exited with status {status}: {stderr}")
        if time.monotonic() > deadline:
            raise RuntimeError("the emulated firmware does not answer")

    def write(self, data: bytes) -> None:
        os.write(self.inp, data)

    def read(self, size: int) -> bytes:
        chunks, got, deadline = [], 0, time.monotonic() + TIMEOUT
        while got < size:
            ready, _, _ = select.select([self.out], [], [], 0.05)
            if ready:
                chunk = os.read(self.out, size - got)
                if chunk:
                    chunks.append(chunk)
                    got += len(chunk)
                    continue
            self._alive(deadline)
        return b"".join(chunks)

    def close(self):
        for fd in (self.inp, self.out):
            try:
                os.close(fd)
            except OSError:
                pass


def qemu_command(target: str, elf: Path) -> list[str]:
    return [
        "qemu-system-arm",
        "-M",
        TARGETS[target]["machine"],
        "-nographic",
        "-monitor",
        "none",
        "-serial",
        "none",
        "-semihosting-config",
        "enable=on,target=native",
        "-icount",
        "shift=0",
        "-kernel",
        str(elf),
    ]


def run_pil(
    scenario: Scenario,
    desc: RobotDescription,
    target: str,
    out: Path,
    compensation: str = "on",
    disturbances: Disturbances | None = None,
    params: dict | None = None,
    sensor_fault: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
) -> tuple[Run, dict]:
    """Build the firmware into ``out/firmware``, run it in QEMU in closed loop with the host plant,
    write ``out/log.csv``, ``out/summary.json`` and ``out/firmware.json``.

    ``sensor_fault(k, q_read, mu_read)`` may corrupt the measurement of instant k in place (fault
    injection). A step the firmware rejects is not an error of the run: main.c holds the last
    safe command (then zero velocity), and firmware.json lists the instants under "faults"; the
    log holds no NaN, so a non-finite reading is logged as the last finite one."""
    spec = check_target(target)
    if shutil.which("qemu-system-arm") is None:
        raise AmgenInputError("qemu-system-arm is not installed (apt-get install qemu-system-arm)")
    parse_compensation(compensation)
    out = Path(out)
    tree = write_firmware(scenario, desc, target, out / "firmware")
    elf = build_firmware(tree)
    precision = spec["real"]
    host = CLoopLibrary(scenario, desc, precision)
    real, dtype, lib = host.real, host.dtype, host.lib
    dist = disturbances or Disturbances()
    plant = resolve_parameters(desc, params)
    model = controller_parameters(desc, plant, dist.mismatch)
    _, plant_pp = host.prepare(plant)
    ctrl_params, _ = host.prepare(model)
    config = host.config(compensation)
    n, T0 = desc.n, scenario.T0
    steps = int(round(scenario.duration / T0)) + 1
    wind, noise_q, noise_mu = (
        np.ascontiguousarray(a, dtype) for a in _sequences(dist, steps, n, T0)
    )
    world_step = getattr(lib, f"am_{scenario_id(scenario)}_world_step")
    task_pose = getattr(lib, f"am_{desc.name}_task_pose")
    ptr = ctypes.POINTER(real)

    with tempfile.TemporaryDirectory(prefix="amgen-pil-") as tmp:
        directory = Path(tmp)
        os.mkfifo(directory / PIPE_IN)
        os.mkfifo(directory / PIPE_OUT)
        process = subprocess.Popen(
            qemu_command(target, elf),
            cwd=directory,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        link = None
        try:
            link = _Link(directory, process)
            head = np.array([MAGIC, dtype.itemsize, config.compensation_on], "<i4").tobytes()
            link.write(head + np.array([config.switch_on], dtype).tobytes() + bytes(ctrl_params))
            status = int(np.frombuffer(link.read(4), "<i4")[0])
            if status != 0:
                raise RuntimeError(f"firmware: am_{desc.name}_prepare returned {status}")
            q, mu = np.array(scenario.q0, dtype), np.array(scenario.mu0, dtype)
            reply_size = 12 + dtype.itemsize * (8 + 2 * n)
            rows, true_xi, ticks, masks, faults = [], [], [], [], []
            for k in progress.track(range(steps), steps, "pil: control steps in QEMU"):
                q_read, mu_read = q + noise_q[k], mu + noise_mu[k]
                if sensor_fault is not None:
                    sensor_fault(k, q_read, mu_read)
                link.write(np.array([k], "<i4").tobytes() + q_read.tobytes() + mu_read.tobytes())
                reply = link.read(reply_size)
                status, mask = (int(v) for v in np.frombuffer(reply[:8], "<i4"))
                if status != 0:
                    faults.append([k, status])
                ticks.append(int(np.frombuffer(reply[8:12], "<u4")[0]))
                values = np.frombuffer(reply[12:], dtype)
                xi, xi_d, mu_K, mu_ref = values[:4], values[4:8], values[8 : 8 + n], values[8 + n :]
                masks.append(mask)
                t = dtype.type(k) * dtype.type(config.compensation.T0)
                read = np.concatenate([q_read, mu_read]).astype(float)
                if rows:  # a log holds no NaN: a non-finite reading is logged as the last one
                    read = np.where(np.isfinite(read), read, rows[-1][1 : 1 + 2 * n])
                rows.append(np.concatenate([[t], read, mu_K, mu_ref, xi, xi_d]).astype(float))
                pose = np.zeros(4, dtype)
                task_pose(q.ctypes.data_as(ptr), ctypes.byref(plant_pp), pose.ctypes.data_as(ptr))
                true_xi.append(pose.astype(float))
                if k + 1 < steps:
                    mu_ref_c = np.ascontiguousarray(mu_ref, dtype)
                    status = world_step(
                        ctypes.byref(plant_pp),
                        ctypes.byref(config),
                        ctypes.c_int(scenario.substeps),
                        wind[k].ctypes.data_as(ptr),
                        mu_ref_c.ctypes.data_as(ptr),
                        q.ctypes.data_as(ptr),
                        mu.ctypes.data_as(ptr),
                    )
                    if status != 0:
                        raise RuntimeError(f"host plant: status {status} at instant {k}")
            link.write(np.array([-1], "<i4").tobytes())
            measured = np.frombuffer(link.read(4 * (1 + 2 * len(MEASURED))), "<u4")
            process.wait(timeout=TIMEOUT)
        finally:
            if link is not None:
                link.close()
            if process.poll() is None:
                process.kill()
                process.wait()
            process.stderr.close()  # read only if QEMU dies (_Link._alive); closed: no warning
    if process.returncode != 0:
        raise RuntimeError(f"the firmware exited with status {process.returncode}")
    log = np.array(rows)
    saturated = saturated_instants(masks, n)
    run = Run(
        scenario,
        f"pil:{target}",
        compensation,
        dist,
        run_columns(n),
        log,
        np.array(true_xi),
        log[:, -4:].copy(),
        saturated,
    )
    run.summary = summarize(run, desc, plant, precision)
    report = firmware_report(scenario, desc, target, tree, measured, ticks)
    report["faults"] = {
        "count": len(faults),
        "instants_and_status": faults,
        "handling": f"main.c sends the last safe command for up to {HOLD_SECONDS} s of "
        "consecutive faulty steps, then zero velocity",
    }
    write_outputs(run, out)
    atomic.write_json(out / "firmware.json", report)
    return run, report


def firmware_report(scenario, desc, target, tree, measured, ticks) -> dict:
    """firmware.json: instructions, stack and sizes (methods stated in the file)."""
    spec = TARGETS[target]
    per_tick = (
        2 * 10000 / float(measured[0])
    )  # the calibration loop: 10000 iterations of 2 instructions
    instructions = {
        name: round(float(measured[1 + 2 * i]) * per_tick / REPEAT, 1)
        for i, name in enumerate(MEASURED)
    }
    stack_measured = {name: int(measured[2 + 2 * i]) for i, name in enumerate(MEASURED)}
    steps = np.array(ticks[1:] or ticks, float) * per_tick
    instructions["control_step_max_in_run"] = float(steps.max())
    instructions["control_step_mean_in_run"] = round(float(steps.mean()), 1)
    instructions["control_step_first"] = float(ticks[0] * per_tick)
    analysis = analyse(tree, scenario, desc, target)
    static = analysis.pop("stack_static")
    rp, sid = f"am_{desc.name}", f"am_{scenario_id(scenario)}"
    names = {
        "fused_terms": f"{rp}_fused_terms",
        "kinematic_control": f"{rp}_kinematic_control",
        "dynamic_compensation": f"{rp}_dynamic_compensation",
        "control_step": f"{sid}_control_step",
        "reference": f"{sid}_reference",
        "saturate": f"{rp}_saturate",
        "prepare": f"{rp}_prepare",
        "task_pose": f"{rp}_task_pose",
        "task_jacobian": f"{rp}_task_jacobian",
    }
    stack = {
        key: max(static["bytes"].get(fn, 0), stack_measured.get(key, 0))
        for key, fn in names.items()
    }
    mhz = spec["mhz"]
    return {
        "scenario": scenario.name,
        "robot": desc.name,
        "target": target,
        "machine": spec["machine"],
        "precision": spec["real"],
        "cpu_flags": spec["cpu_flags"],
        "instructions": instructions,
        "instructions_method": (
            "QEMU -icount shift=0 (1 ns of virtual time per guest instruction) and SysTick on "
            f"the 25 MHz processor clock: one tick = {per_tick:.1f} instructions (calibrated in "
            "the firmware with 10000 iterations of a 2-instruction loop). Per function: "
            f"{REPEAT} calls at the last state of the run, divided by {REPEAT} (resolution "
            f"{per_tick / REPEAT:.2f} instructions; includes the call and loop overhead, a few "
            "instructions). control_step_max/mean_in_run: every step of the run measured singly "
            f"(resolution {per_tick:.0f} instructions), the first step (the path's global scan) "
            "apart."
        ),
        "time_estimate_us": {k: round(v / mhz, 2) for k, v in instructions.items()},
        "time_estimate_method": f"instructions / {mhz} MHz, assuming one instruction per cycle: "
        "an estimate",
        "stack_bytes": stack,
        "stack_bytes_static": static["bytes"],
        "stack_bytes_measured": stack_measured,
        "stack_method": (
            "max of (a) static: GCC -fstack-usage frames summed along the deepest path of the "
            "-fcallgraph-info=su call graph (library callees without frame information: "
            f"{', '.join(static['callees_without_frame_info'])} count 0) and (b) measured: the "
            "stack painted with a pattern, one call at the last state, the lowest overwritten word "
            "(libm included)"
        ),
        **analysis,
        "budgets": budgets(target, instructions, stack, analysis),
    }


def budgets(target: str, instructions: dict, stack: dict, analysis: dict) -> dict:
    """The issue's budgets (paper robot, float, Cortex-M4F); reported for every target."""
    checks = {
        "control_step_instructions<=10000": max(
            instructions["control_step"], instructions["control_step_max_in_run"]
        )
        <= 10000,
        "control_step_stack<=2048": stack["control_step"] <= 2048,
        "model_controller_reference_flash<=32768": analysis["size_bytes"][
            "model_controller_reference_flash"
        ]
        <= 32768,
        "no_soft_double": not analysis["soft_double_routines"],
        "controller_needs_only_libm": all(
            s.startswith("am_") or s in LIBM
            for s in analysis["library_symbols_referenced"].get("controller", [])
        ),
    }
    return {"applies_to": "paper robot, cortex-m4f (float)", "target": target, **checks}


LIBM = {
    f + suffix
    for f in ("sin", "cos", "tan", "atan", "atan2", "sqrt", "exp", "pow", "tanh", "ceil", "fabs")
    for suffix in ("", "f")
}


def compare_logs(a: np.ndarray, b: np.ndarray, columns: list[str]) -> dict:
    """Per column: max |a - b| and max |a - b| / max(|b| over the column, 1e-300)."""
    result = {}
    for j, name in enumerate(columns):
        diff = np.abs(a[:, j] - b[:, j])
        scale = max(float(np.max(np.abs(b[:, j]))), 1e-300)
        result[name] = {
            "max_abs": float(diff.max()),
            "max_rel": float(diff.max() / scale),
            "identical": bool(np.array_equal(a[:, j], b[:, j])),
        }
    return result


def pil_command(
    spec: str,
    robot: str | None,
    target: str,
    out: Path,
    compensation: str = "on",
    disturbance: str | None = None,
    seed: int = 1,
    params: str | None = None,
) -> str:
    """``amgen pil``: validate everything, run, write the outputs; a summary line."""
    from amgen.control.firmware import load_case
    from amgen.control.simulate import parse_disturbance
    from amgen.model.parameter_file import load_parameter_file

    check_target(target)
    parse_compensation(compensation)
    scenario, desc = load_case(spec, robot)
    dist = parse_disturbance(disturbance, desc.n, seed)
    values = load_parameter_file(params, desc) if params else None
    run, report = run_pil(scenario, desc, target, Path(out), compensation, dist, values)
    s, ins = run.summary, report["instructions"]
    return (
        f"{s['scenario']} (pil {target}, {s['precision']}): RMSE position "
        f"{s['rmse_position']:.4f} m; control step {ins['control_step']:.0f} instructions "
        f"(max in run {ins['control_step_max_in_run']:.0f}), stack "
        f"{report['stack_bytes']['control_step']} B, model+controller+reference "
        f"{report['size_bytes']['model_controller_reference_flash']} B flash -> {out}/log.csv, "
        "summary.json, firmware.json"
    )
