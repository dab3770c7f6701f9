"""Progress of the long commands (amgen/progress.py, issue 13): a bar on a terminal, nothing on a
pipe, nothing with --quiet. The helper is checked on a pseudo-terminal and a pipe; a real
``amgen generate`` shows it too (``montecarlo``: tests/test_montecarlo.py)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import on_a_terminal, require

from amgen.cli import parser

AMGEN = str(Path(sys.executable).parent / "amgen")
LONG_COMMANDS = {
    "generate": [],
    "experiments": [],
    "identify": ["log.csv"],
    "pil": ["paper-position-1", "--target", "cortex-m4f", "--out", "x"],
    "montecarlo": ["paper-trajectory", "--runs", "1"],
}

TRACKED = """
import sys, time
from amgen import progress
progress.silence({quiet})
for _ in progress.track(range(5), 5, "stage of work", "item", name=lambda i: f"item {{i}}"):
    time.sleep(0.01)
"""


def track_on_a_terminal(quiet: bool) -> str:
    return on_a_terminal([sys.executable, "-c", TRACKED.format(quiet=quiet)])


def test_a_bar_on_a_terminal_names_the_stage_and_counts():
    shown = track_on_a_terminal(quiet=False)
    assert "stage of work" in shown and "5/5" in shown and "item 4" in shown
    assert "item/s" in shown or "s/item" in shown  # the rate (and so the time left)


def test_silenced_no_bar_on_a_terminal():
    assert track_on_a_terminal(quiet=True) == ""


def test_no_bar_on_a_pipe():
    result = subprocess.run(
        [sys.executable, "-c", TRACKED.format(quiet=False)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0 and result.stderr == ""


@pytest.mark.parametrize("command", sorted(LONG_COMMANDS))
def test_every_long_command_takes_quiet(command):
    args = parser().parse_args([command, *LONG_COMMANDS[command], "--quiet"])
    assert args.quiet is True
    assert parser().parse_args([command, *LONG_COMMANDS[command]]).quiet is False


def test_generate_shows_the_robot_being_derived(tmp_path):
    args = [AMGEN, "generate", "--robot", "paper"]
    shown = on_a_terminal([*args, "--out", str(tmp_path / "a")])
    assert "generate" in shown and "1/1" in shown and "paper" in shown
    assert on_a_terminal([*args, "--quiet", "--out", str(tmp_path / "b")]) == ""
    piped = subprocess.run(
        [*args, "--out", str(tmp_path / "c")], capture_output=True, text=True, timeout=600
    )
    assert piped.returncode == 0 and piped.stderr == ""


def test_pil_shows_the_control_steps_in_qemu(tmp_path):
    require(shutil.which("qemu-system-arm") is not None, "qemu-system-arm")
    args = [AMGEN, "pil", "paper-trajectory", "--target", "cortex-m4f"]
    shown = on_a_terminal([*args, "--out", str(tmp_path / "a")])
    assert "pil: control steps in QEMU" in shown and "1501/1501" in shown
    assert on_a_terminal([*args, "--quiet", "--out", str(tmp_path / "b")]) == ""
    piped = subprocess.run(
        [*args, "--out", str(tmp_path / "c")], capture_output=True, text=True, timeout=900
    )
    assert piped.returncode == 0 and piped.stderr == ""  # and no ResourceWarning note either
