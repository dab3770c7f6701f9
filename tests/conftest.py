"""Shared fixtures: every test that takes ``robot`` runs on every bundled robot; a command's
stderr on a pseudo-terminal (progress bars)."""

import fcntl
import os
import pty
import select
import struct
import subprocess
import termios

import pytest

from amgen.model.description import bundled_robots, load_description


@pytest.fixture(params=bundled_robots())
def robot(request):
    return load_description(request.param)


@pytest.fixture
def paper():
    return load_description("paper")


def require(available: bool, what: str) -> None:
    """Skip a test whose tool or data is missing on a developer's machine; in CI (``CI=true``)
    fail instead: there a missing tool is a broken setup, never a passing check."""
    if available:
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{what} is missing in CI (.ci/run installs every tool the tests need)")
    pytest.skip(f"{what} is missing")


def on_a_terminal(command: list[str]) -> str:
    """What ``command`` writes to stderr when stderr is a pseudo-terminal of 100 x 30 characters
    (stdout goes to /dev/null); the command must succeed."""
    leader, follower = pty.openpty()
    # a terminal of 100 x 30 characters (a fresh pty has 0 x 0, which no user's terminal has)
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    proc = subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=follower,
    )
    os.close(follower)
    chunks = []
    while True:
        ready, _, _ = select.select([leader], [], [], 1.0)
        if ready:
            try:
                data = os.read(leader, 4096)
            except OSError:  # the other side closed
                break
            if not data:
                break
            chunks.append(data)
        elif proc.poll() is not None:
            break
    proc.wait(600)
    os.close(leader)
    assert proc.returncode == 0
    return b"".join(chunks).decode(errors="replace")
