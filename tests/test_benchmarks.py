"""The benchmark scripts run (issue 11: "a benchmark in the repo that anyone can rerun").

Each script is run once in a configuration of a few seconds (few calls, one repeat, the smallest
robot or chain); the test checks that it exits 0 and prints its table. No timing is asserted:
timings are never a pass/fail criterion. A script whose helpers changed under it (as
``c_timings.py`` once did, calling ``benchmark.write_harness`` with an old signature) fails here.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RUNS = {
    "benchmark.py": (
        [
            "--calls", "100", "--repeats", "1", "--py-calls", "10", "--batch", "50",
            "--no-scaling", "--no-generation-time",
        ],
        "mu_dot from (q, mu, mu_ref)",
    ),
    "c_timings.py": (["--robot", "paper", "--calls", "10", "--repeats", "1"], "| fused |"),
    "closed_loop.py": (["--steps", "20", "--repeats", "1"], "fixed cost of one call"),
    "fd_revisions.py": (
        ["--against", "HEAD", "--robot", "paper", "--calls", "100", "--repeats", "1"],
        "| paper |",
    ),
    "python_speed.py": (["--steps", "20", "--repeats", "1", "--batch", "50"], "| fused_terms |"),
    "stages.py": (["paper"], "| derivation |"),
    "scaling.py": (["--joints", "2"], "`fused_terms` ops"),
    "snapping.py": (["--robot", "borinot"], "| borinot | fused_terms |"),
}  # fmt: skip


@pytest.mark.parametrize("script", sorted(RUNS))
def test_benchmark_runs(script, tmp_path):
    args, marker = RUNS[script]
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert marker in done.stdout, done.stdout[-3000:]
