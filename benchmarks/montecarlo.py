"""Throughput of ``amgen montecarlo`` versus workers (a benchmark, not a test: timings vary).

    python benchmarks/montecarlo.py [--runs N] [--repeats R] [--compensation on] [--out DIR]

Runs the same study (``paper-trajectory``, full 150 s, the bundled --vary) with 1 and 2 local
Dask workers and on a cluster started from the ``dask scheduler`` / ``dask worker`` command lines
on 127.0.0.1 (2 worker processes, 1 thread each), R times each, interleaved; prints and writes
``DIR/throughput.json`` with the wall times and their medians: ``process`` (the command),
``study`` (its own clock: local cluster start-up included; the external cluster is started before
the clock), ``runs`` (first task submitted to last row written: the throughput); then prints the
README's table (runs/s, speed-up over one worker, CPU per run, CPU share per worker).

Also the machine's own ceiling, without Dask: the same rows computed by one plain Python process,
then by two started together (each the whole study, as a worker's tasks compute it). On a machine
whose two cores share more than they look (caches, memory, a hypervisor's scheduling), two
processes do not run at twice the rate of one; the ratio of Dask's speed-up to that one is what
the scheduling costs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def external_cluster(port: int, directory: Path):
    """A cluster started as a user would: ``dask scheduler`` and ``dask worker --nworkers 2``."""
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port)]
        + ["--dashboard-address", ":0"],
        **quiet,
    )
    worker = subprocess.Popen(
        [str(BIN / "dask"), "worker", address, "--nworkers", "2", "--nthreads", "1"]
        + ["--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(directory)],
        **quiet,
    )
    try:
        from dask.distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        worker.terminate()
        scheduler.terminate()
        worker.wait(30)
        scheduler.wait(30)


def study(runs, out, compensation, extra):
    start = time.perf_counter()
    subprocess.run(
        [
            str(BIN / "amgen"),
            "montecarlo",
            "paper-trajectory",
            "--runs",
            str(runs),
            "--compensation",
            compensation,
            "--quiet",
            "--out",
            str(out),
            *extra,
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - start
    ex = json.loads((out / "summary.json").read_text())["execution"]
    return {
        "process": wall,
        "study": ex["wall_seconds"],
        "runs": ex["runs_seconds"],
        "cpu_per_run": ex["cpu_seconds_per_run"],
        "cpu_share": ex["cpu_share"],
    }


CEILING = """
import sys, time
from amgen.control import montecarlo as mc
spec = mc.make_spec("paper-trajectory", None, None, 1, mc.parse_variants(sys.argv[2]), None)
mc.simulate_runs(spec, range(4))  # load the built loop first
start = time.perf_counter()
mc.simulate_runs(spec, range(int(sys.argv[1])))
print(time.perf_counter() - start)
"""


def processes_side_by_side(runs: int, compensation: str, count: int) -> float:
    """Wall time of ``count`` plain processes computing the study's rows at once (the slowest)."""
    command = [sys.executable, "-c", CEILING, str(runs), compensation]
    started = [subprocess.Popen(command, stdout=subprocess.PIPE, text=True) for _ in range(count)]
    return max(float(p.communicate()[0]) for p in started)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--compensation", default="on")
    ap.add_argument("--out", default="out/bench-montecarlo")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {
        "runs": args.runs,
        "repeats": args.repeats,
        "compensation": args.compensation,
        "cpus": os.cpu_count(),
        "load_average_before": os.getloadavg(),
        "configs": {},
    }
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    configs = {
        "local, 1 worker": ["--workers", "1"],
        "local, 2 workers": ["--workers", "2"],
        "dask scheduler + dask worker --nworkers 2": ["--scheduler", address],
    }
    results["configs"] = {label: [] for label in configs}
    ceiling = {"one": [], "two": []}
    with tempfile.TemporaryDirectory() as tmp, external_cluster(port, Path(tmp)):
        for repeat in range(args.repeats):  # interleaved: a host whose speed drifts hits all alike
            for label, extra in configs.items():
                wall = study(args.runs, out / "study", args.compensation, extra)
                results["configs"][label].append(wall)
                print(repeat, label, wall, flush=True)
            for key, count in (("one", 1), ("two", 2)):
                ceiling[key].append(processes_side_by_side(args.runs, args.compensation, count))
            print(repeat, "without Dask", ceiling, flush=True)
    one, two = (statistics.median(ceiling[k]) for k in ("one", "two"))
    results["machine_ceiling"] = {
        "one_process_seconds": one,
        "two_processes_seconds": two,
        "speed_up": 2 * one / two,
    }
    results["load_average_after"] = os.getloadavg()
    for label, walls in results["configs"].items():
        for key in ("cpu_per_run", "cpu_share"):
            med = statistics.median(w[key] for w in walls)
            results.setdefault(f"median_{key}", {})[label] = med
        for key in ("study", "runs"):
            med = statistics.median(w[key] for w in walls)
            results.setdefault(f"median_{key}_seconds", {})[label] = med
            results.setdefault(f"{key}_runs_per_second", {})[label] = args.runs / med
    (out / "throughput.json").write_text(json.dumps(results, indent=2) + "\n")
    print(table(results))


def table(results: dict) -> str:
    """The README's table: throughput per configuration, its speed-up over one local worker."""
    rate = results["runs_runs_per_second"]
    one = rate["local, 1 worker"]
    lines = [
        f"{results['runs']} runs of paper-trajectory (compensation {results['compensation']}), "
        f"medians of {results['repeats']}; load average {results['load_average_before'][0]:.1f} "
        f"before, {results['load_average_after'][0]:.1f} after",
        "",
        "| configuration | runs/s | speed-up over 1 worker | CPU per run [s] | CPU share |",
        "|---|---|---|---|---|",
    ]
    for label in results["configs"]:
        lines.append(
            f"| {label} | {rate[label]:.2f} | {rate[label] / one:.2f} | "
            f"{results['median_cpu_per_run'][label]:.4f} | "
            f"{results['median_cpu_share'][label]:.2f} |"
        )
    ceiling = results["machine_ceiling"]
    two = rate["local, 2 workers"] / one
    lines += [
        "",
        f"Without Dask, two plain processes side by side ran {ceiling['speed_up']:.2f}x the rate "
        f"of one ({ceiling['one_process_seconds']:.2f} s alone, "
        f"{ceiling['two_processes_seconds']:.2f} s side by side): 2 local workers reach "
        f"{two / ceiling['speed_up']:.0%} of that.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
