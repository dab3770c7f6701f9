"""Import only what a command needs (issue 11): simulating a bundled scenario whose code was
generated before imports neither SymPy, CasADi, matplotlib nor scipy (amgen/runtime/inputs.py
finds the cached code by a digest of its inputs), and an edited scenario is rendered afresh."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from amgen import resources

HEAVY = ("sympy", "casadi", "matplotlib", "scipy")
PROBE = """
import sys
{before}
from amgen.cli import main
status = main(sys.argv[1:])
print(" ".join(m for m in {heavy!r} if m in sys.modules))
sys.exit(status)
"""


def heavy_modules(args, before: str = "") -> list[str]:
    """The heavy modules in sys.modules after ``amgen ARGS`` ran in a fresh interpreter."""
    result = subprocess.run(
        [sys.executable, "-c", PROBE.format(before=before, heavy=HEAVY), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()[-1].split()


def test_the_probe_sees_a_heavy_import(tmp_path):
    args = ["simulate", "--list"]
    assert heavy_modules(args, before="import scipy") == ["scipy"]


def test_simulate_a_bundled_scenario_imports_no_heavy_library(tmp_path):
    for backend in ("c", "python"):
        args = ["simulate", "paper-position-1", "--backend", backend]
        heavy_modules([*args, "--out", str(tmp_path / "first")])  # may render into the cache
        assert heavy_modules([*args, "--out", str(tmp_path / backend)]) == [], backend


def read_log(directory: Path) -> np.ndarray:
    return np.loadtxt(directory / "log.csv", delimiter=",", skiprows=1)


def test_an_edited_scenario_is_rendered_again(tmp_path):
    """The C loop's reference is generated code: after an edit of its expression the C log must
    follow the new expression, i.e. equal the Python backend's (bit-identical backends)."""
    source = (resources.scenarios() / "paper-trajectory.toml").read_text()
    scenario = tmp_path / "mine.toml"
    amgen = [str(Path(sys.executable).parent / "amgen"), "simulate", str(scenario)]
    logs = {}
    for edit, text in (("before", source), ("after", source.replace("0.35*t", "0.3*t"))):
        assert text != source or edit == "before"
        scenario.write_text(text.replace("duration = 150.0", "duration = 5.0"))
        for backend in ("c", "python"):
            out = tmp_path / f"{edit}-{backend}"
            subprocess.run(
                [*amgen, "--backend", backend, "--out", str(out)], check=True, capture_output=True
            )
            logs[edit, backend] = read_log(out)
    assert np.array_equal(logs["after", "c"], logs["after", "python"])
    assert np.array_equal(logs["before", "c"], logs["before", "python"])
    assert not np.array_equal(logs["before", "c"], logs["after", "c"])


def _sympy_cache_size(environment: dict) -> str:
    """SymPy's cache size in a fresh interpreter that imports amgen, then SymPy."""
    probe = "import amgen, sympy.core.cache as cache; print(cache.SYMPY_CACHE_SIZE)"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=environment, check=True
    )
    return result.stdout.strip()


def test_importing_amgen_enlarges_sympys_cache_unless_the_user_sized_it():
    environment = {k: v for k, v in os.environ.items() if k != "SYMPY_CACHE_SIZE"}
    assert _sympy_cache_size(environment) == "100000"  # SymPy's own default is 1000
    assert _sympy_cache_size({**environment, "SYMPY_CACHE_SIZE": "500"}) == "500"


def _own_robot(tmp_path, mass="0.35") -> Path:
    """The paper robot under another name (so not bundled), link 1's mass as given."""
    text = (resources.robots() / "paper.toml").read_text()
    for old, new in (
        ('name = "paper"', 'name = "mine"'),
        ("m1 = { value = 0.35", f"m1 = {{ value = {mass}"),
    ):
        assert text.count(old) == 1
        text = text.replace(old, new)
    path = tmp_path / f"mine-{mass}.toml"
    path.write_text(text)
    return path


def test_a_robot_of_ones_own_is_derived_once_not_in_every_process(tmp_path):
    """The loader records the tree it derived under a digest of the description and amgen's
    sources (amgen/runtime/inputs.py): a later process finds it without importing SymPy (before,
    every command derived the robot again: 30 s for each `amgen simulate` of a 7-joint arm)."""
    args = ["simulate", "paper-position-1", "--robot", str(_own_robot(tmp_path)), "--backend", "c"]
    heavy_modules([*args, "--out", str(tmp_path / "first")])
    assert heavy_modules([*args, "--out", str(tmp_path / "second")]) == []


def test_the_tree_index_is_keyed_by_the_description_and_checks_the_tree(tmp_path, monkeypatch):
    from amgen.model.description import load_description
    from amgen.runtime import loader

    monkeypatch.setenv("AMGEN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(loader, "_TREES", {})
    derived = []
    real = loader.derived_model
    monkeypatch.setattr(loader, "derived_model", lambda desc: derived.append(desc) or real(desc))
    mine = load_description(_own_robot(tmp_path))
    tree = loader.generated_tree(mine)
    loader._TREES.clear()  # as in another process
    assert loader.generated_tree(mine) == tree and len(derived) == 1
    heavier = loader.generated_tree(load_description(_own_robot(tmp_path, "0.5")))
    assert heavier != tree and len(derived) == 2
    shutil.rmtree(tree)  # the recorded tree is gone: derived again
    loader._TREES.clear()
    assert loader.generated_tree(mine) == tree and tree.is_dir() and len(derived) == 3
