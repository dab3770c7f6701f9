"""The hand-written Python is ruff clean with the rule set of pyproject.toml (lines <= 100) and
formatted by ruff format; generated/ is excluded there (it is checked by its own tests)."""

import shutil
import subprocess

from conftest import require

from amgen import resources


def ruff(*args):
    root = resources.checkout()
    return subprocess.run(["ruff", *args, str(root)], capture_output=True, text=True, cwd=root)


def test_ruff_check_is_clean():
    require(shutil.which("ruff") is not None, "ruff (the dev extra of pyproject.toml)")
    result = ruff("check")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_is_clean():
    require(shutil.which("ruff") is not None, "ruff (the dev extra of pyproject.toml)")
    result = ruff("format", "--check")
    assert result.returncode == 0, result.stdout + result.stderr
