"""Shared fixtures: every test that takes ``robot`` runs on every bundled robot; a robot small
enough to work out by hand (``spinner``); a command's stderr on a pseudo-terminal (progress
bars); the Pythagorean reduction's tree route and the benchmark scripts, for the tests that
compare with them."""

import fcntl
import importlib.util
import os
import pty
import select
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest
import sympy as sp

from amgen.model.description import bundled_robots, load_description


@pytest.fixture(params=bundled_robots())
def robot(request):
    return load_description(request.param)


@pytest.fixture
def paper():
    return load_description("paper")


SPINNER = """
[robot]
name = "spinner"
summary = "one point mass on a vertical joint"
[parameters]
m_u = { value = 2.0, unit = "kg", doc = "platform" }
I_u = { value = 0.1, unit = "kg m^2", doc = "platform yaw inertia" }
m1 = { value = 0.5, unit = "kg", doc = "the spinning mass" }
I1 = { value = 0.01, unit = "kg m^2", doc = "link inertia about the joint" }
l = { value = 0.3, unit = "m", doc = "arm length" }
g0 = { value = 9.81, unit = "m/s^2", doc = "gravity" }
Gp = { value = [1.0, 1.0, 1.0, 1.0, 1.0], doc = "gains" }
Gb = { value = [1.0, 1.0, 1.0, 1.0, 1.0], doc = "gains" }
Gd = { value = [1.0, 1.0, 1.0, 1.0, 1.0], doc = "gains" }
[base]
mass = "m_u"
yaw_inertia = "I_u"
gravity = "g0"
[arm]
mount = [0, 0, 0]
[[arm.joint]]
name = "q1"
axis = [0, 0, 1]
mass = "m1"
mass_offset = ["l", 0, 0]
inertia = "I1"
[end_effector]
offset = ["l", 0, 0]
orientation = { psi = 1, q1 = 1 }
"""


@pytest.fixture
def spinner(tmp_path):
    """A mass m1 on an arm of length l about a vertical joint at the platform's centre, with the
    platform's yaw inertia I_u and the link's axial inertia I1."""
    path = tmp_path / "spinner.toml"
    path.write_text(SPINNER, encoding="utf-8")
    return load_description(str(path))


def structure(e):
    """The tree of ``e`` with its arguments in their order (``srepr`` sorts them): equal for two
    expressions built the same way, not only equal ones."""
    return (type(e).__name__, tuple(map(structure, e.args))) if e.args else sp.srepr(e)


def reduce_pythagorean(expr: sp.Expr) -> sp.Expr:
    """The expression-tree route of the Pythagorean reduction, the reference of the ring route
    (``simplify.pythagorean_monomials``, ``simplify.pythagorean_polynomial``): expand, replace
    each ``sin(a)**k``, k >= 2, by ``(1 - cos(a)**2)**(k // 2) * sin(a)**(k % 2)``, expand again."""
    expanded = sp.expand(expr)

    def is_even_sine_power(e):
        return e.is_Pow and isinstance(e.base, sp.sin) and e.exp.is_Integer and e.exp >= 2

    def rewrite(e):
        half, rest = divmod(int(e.exp), 2)
        return (1 - sp.cos(e.base.args[0]) ** 2) ** half * e.base**rest

    return sp.expand(expanded.replace(is_even_sine_power, rewrite))


def benchmark_script(name: str):
    """``benchmarks/<name>.py`` as a module, loaded by path (``benchmarks/`` is not a package) and
    registered under its name, as ``dataclasses`` needs of a module that defines one."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"amgen_benchmarks_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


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


def expression_trees(leaves, exponents, *operations, max_leaves: int = 12):
    """A hypothesis strategy of random SymPy trees over ``leaves``: sums, differences, products,
    powers (exponents drawn from ``exponents``), sines, cosines, negations, and ``operations``
    (each a function of the children's strategy to a strategy of trees)."""
    from hypothesis import strategies as st

    def combined(children):
        pair = st.tuples(children, children)
        return st.one_of(
            pair.map(lambda p: p[0] + p[1]),
            pair.map(lambda p: p[0] - p[1]),
            pair.map(lambda p: p[0] * p[1]),
            st.tuples(children, exponents).map(lambda p: p[0] ** p[1]),
            children.map(sp.sin),
            children.map(sp.cos),
            children.map(lambda e: -e),
            *(operation(children) for operation in operations),
        )

    return st.recursive(leaves, combined, max_leaves=max_leaves)
