"""Issue 10, part 4: interrupted commands leave every output old or new, never torn; an
interrupted `amgen experiments` followed by `--resume` gives the results of an uninterrupted run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from amgen import atomic

# A real `amgen` process whose CSV writer pauses half-way through the rows (so that the signal
# lands mid-write, deterministically); everything else is the command as users run it.
SLOW_WRITER = """
import csv, sys, time
original = csv.writer
class Slow:
    def __init__(self, f, *a, **k):
        self.f, self.w = f, original(f, *a, **k)
    def writerow(self, row):
        self.w.writerow(row)
    def writerows(self, rows):
        rows = list(rows)
        for i, row in enumerate(rows):
            self.w.writerow(row)
            if i == len(rows) // 2:
                self.f.flush()
                sys.stderr.write("HALF\\n"); sys.stderr.flush()
                time.sleep(120)
csv.writer = Slow
sys.argv = ["amgen"] + sys.argv[1:]
from amgen.cli import main
sys.exit(main())
"""


def amgen(*args, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "amgen.cli", *map(str, args)],
        capture_output=True,
        text=True,
        **kwargs,
    )


def default_sigint():
    """The child's SIGINT as a terminal gives it: a process started with SIGINT ignored keeps
    it ignored (Python installs KeyboardInterrupt only over SIG_DFL), and a test runner's worker
    may have inherited SIG_IGN (it did in CI, from another test in the same worker)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def temporaries(folder: Path):
    return sorted(p.name for p in folder.rglob(".*.tmp"))


# Interrupts ``atomic.write_bytes`` at its 1st, 2nd, ... executed line (in any frame, the standard
# library's included), as a signal's handler may between any two lines, until a write completes;
# exit 1 at the first interruption that leaves a torn file or a temporary one.
INTERRUPT_EVERY_LINE = """
import sys
from pathlib import Path
from amgen import atomic

path = Path(sys.argv[1]) / "log.csv"
old, new = b"old\\n", b"new\\n" * 1000
for n in range(1, 10_000):
    path.write_bytes(old)
    left = [n]
    def trace(frame, event, arg):
        if event == "line" and left[0] > 0:
            left[0] -= 1
            if left[0] == 0:
                raise KeyboardInterrupt
        return trace
    sys.settrace(trace)
    try:
        atomic.write_bytes(path, new)
    except KeyboardInterrupt:
        pass
    finally:
        sys.settrace(None)
    leftovers = sorted(p.name for p in path.parent.glob(".*.tmp"))
    if path.read_bytes() not in (old, new) or leftovers:
        sys.exit(f"interrupted at line {n}: {leftovers or 'a torn file'}")
    if left[0] > 0:  # it ran to the end: every line has been interrupted once
        print(n)
        break
"""


def test_an_interruption_at_any_line_of_a_write_leaves_old_or_new_and_no_temporary(tmp_path):
    """Each interrupted write leaves the old file or the new one and no temporary file, and the
    next write works. With ``tempfile.mkstemp`` an interruption between its creation of the file
    and its return left a ``.log.csv.*.tmp`` (once in CI, from a SIGTERM), and one inside its
    lock hung every later write (hence a process with a timeout)."""
    done = subprocess.run(
        [sys.executable, "-c", INTERRUPT_EVERY_LINE, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 20  # the lines of a write, all interrupted once
    assert (tmp_path / "log.csv").read_bytes() == b"new\n" * 1000


@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_mid_write_leaves_the_old_file(tmp_path, signum, status):
    out = tmp_path / "sim"
    old = amgen(
        "simulate", "paper-position-1", "--backend", "c", "--compensation", "off", "--out", out
    )
    assert old.returncode == 0, old.stderr
    before = {name: (out / name).read_bytes() for name in ("log.csv", "summary.json")}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            SLOW_WRITER,
            "simulate",
            "paper-position-1",
            "--backend",
            "c",
            "--out",
            str(out),
        ],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    assert proc.stderr.readline().strip() == "HALF"  # half of the new log.csv is on disk ...
    assert temporaries(out), "the new log is written beside the old one"
    proc.send_signal(signum)  # ... and the command is interrupted
    proc.wait(timeout=60)
    assert proc.returncode == status
    assert {name: (out / name).read_bytes() for name in before} == before
    assert temporaries(out) == []


def test_interrupting_at_any_time_gives_old_or_new(tmp_path):
    """No pauses: SIGTERM at several moments of a real run; log.csv and summary.json are always
    byte-identical to the old run's or to an uninterrupted new run's."""
    args = ["simulate", "paper-position-1", "--backend", "c"]
    new_out, out = tmp_path / "new", tmp_path / "sim"
    assert amgen(*args, "--out", new_out).returncode == 0
    assert amgen(*args, "--compensation", "off", "--out", out).returncode == 0
    files = ("log.csv", "summary.json")
    old = {f: (out / f).read_bytes() for f in files}
    new = {f: (new_out / f).read_bytes() for f in files}
    seen = set()
    for delay in (0.02, 0.1, 0.3, 1.5):  # the whole command takes ~0.3 s (issue 11)
        for f in files:  # back to the old state
            atomic.write_bytes(out / f, old[f])
        proc = subprocess.Popen(
            [sys.executable, "-m", "amgen.cli", *args, "--out", str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
        for f in files:
            content = (out / f).read_bytes()
            assert content in (old[f], new[f]), (delay, f)
            seen.add((f, content == new[f]))
        assert temporaries(out) == []
    assert ("log.csv", False) in seen  # the interruption did land before the write at least once


def test_experiments_resume_equals_an_uninterrupted_run(tmp_path):
    args = ["experiments", "--scenario", "paper-position-1", "--workers", "1"]
    full = amgen(*args, "--out", tmp_path / "full")
    assert full.returncode == 0, full.stderr
    out = tmp_path / "cut"
    proc = subprocess.Popen(
        [sys.executable, "-m", "amgen.cli", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    deadline = time.time() + 600
    while len(list(out.glob("runs/*/settings.json"))) < 2 and time.time() < deadline:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the command and its worker
    proc.wait(timeout=120)
    assert proc.returncode != 0 and not (out / "results.json").exists()
    done = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/settings.json")}
    assert 2 <= len(done) < 8
    resumed = amgen(*args, "--out", out, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "results.json").read_bytes() == (tmp_path / "full" / "results.json").read_bytes()
    for name, mtime in done.items():  # the finished runs were skipped, not redone
        assert (out / "runs" / name / "settings.json").stat().st_mtime_ns == mtime
    assert len(list(out.glob("runs/*/settings.json"))) == 8


def test_resume_redoes_a_run_whose_settings_changed(tmp_path):
    from amgen.control import experiments

    job = ("paper-position-1", "c", "ideal", "on")
    digest = experiments.settings_hash(*job)
    assert digest == experiments.settings_hash(*job)
    assert digest != experiments.settings_hash("paper-position-1", "python", "ideal", "on")
    directory = tmp_path / "run"
    directory.mkdir()
    (directory / "log.csv").write_text("t\n")
    (directory / "summary.json").write_text(json.dumps({"rmse_position": 1.0}))
    atomic.write_json(directory / "settings.json", {"settings_hash": digest})
    assert experiments._finished(directory, digest) == {"rmse_position": 1.0}
    assert experiments._finished(directory, "0" * 64) is None
    (directory / "log.csv").unlink()
    assert experiments._finished(directory, digest) is None


def test_concurrent_writers_on_one_directory_keep_pairs_consistent(tmp_path):
    """Two processes writing a (log, summary) pair into the same directory many times: under
    atomic.locked every final pair, and every pair read under the lock, comes from one writer."""
    script = (
        "import sys\nfrom amgen import atomic\n"
        "name, folder = sys.argv[1], sys.argv[2]\n"
        "for i in range(40):\n"
        "    with atomic.locked(folder):\n"
        "        atomic.write_text(folder + '/log.csv', (name + '\\n') * 20000)\n"
        "        atomic.write_text(folder + '/summary.json', name)\n"
    )
    folder = tmp_path / "out"
    folder.mkdir()
    procs = [
        subprocess.Popen([sys.executable, "-c", script, name, str(folder)]) for name in ("a", "b")
    ]
    mismatches = checks = 0
    while any(p.poll() is None for p in procs):
        with atomic.locked(folder):
            if (folder / "summary.json").exists():
                summary = (folder / "summary.json").read_text()
                log = (folder / "log.csv").read_text()
                checks += 1
                mismatches += log != (summary + "\n") * 20000
    assert all(p.wait() == 0 for p in procs)
    assert mismatches == 0 and checks > 0
    final = (folder / "summary.json").read_text()
    assert (folder / "log.csv").read_text() == (final + "\n") * 20000
