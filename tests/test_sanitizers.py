"""Issue 10, parts 2 and 3: the generated C, c_runtime/ and the example built with
-fsanitize=address,undefined -fno-sanitize-recover=all under gcc and clang, driven through every
entry point by tests/fuzz/driver.c (the contracts of tests/fuzz/contract.h, on NaN, infinities,
huge and subnormal values, NULL outputs); and each libFuzzer harness run briefly on its committed
seed corpus. Zero findings: any sanitizer report or broken contract aborts the program."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import require

from amgen import resources
from amgen.control.refcode import scenario_files, scenario_id
from amgen.control.scenario import bundled_scenarios, load_scenario
from amgen.model.description import bundled_robots, load_description

ROOT = resources.checkout()
GENERATED, RUNTIME, FUZZ = ROOT / "generated" / "c", ROOT / "c_runtime", ROOT / "tests" / "fuzz"
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
DESCRIPTIONS = {load_description(b).name: b for b in bundled_robots()}  # C name -> bundled
ROBOTS = list(DESCRIPTIONS)
FAMILIES = ["prepare", "model", "regressor", "kinematic", "compensation", "saturate", "plant"]
# the firmware control step of each robot's first bundled scenario (robots without one: none)
SCENARIOS = {}
for _name, _ in bundled_scenarios():
    SCENARIOS.setdefault(load_description(load_scenario(_name).robot).name, _name)
ENV = dict(
    os.environ,
    ASAN_OPTIONS="detect_leaks=1:abort_on_error=1",
    UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
)


def robot_defines(name):
    return [
        f'-DAM_HEADER="am_{name}_control.h"',
        f"-DAMR(x)=am_{name}_##x",
        f"-DAMU(x)=AM_{name.upper()}_##x",
    ]


def sources(name):
    return [
        GENERATED / f"am_{name}.c",
        GENERATED / f"am_{name}_control.c",
        RUNTIME / "am_linalg.c",
    ]


def step_family(name, directory: Path):
    """(defines, sources) of the step family: the loop and reference C of the robot's scenario,
    written into ``directory``; none for a robot without a bundled scenario."""
    if name not in SCENARIOS:
        return [], []
    scenario = load_scenario(SCENARIOS[name])
    sid = scenario_id(scenario)
    desc = load_description(DESCRIPTIONS[name])
    for rel, text in scenario_files(scenario, desc, backends=("c",)).items():
        (directory / Path(rel).name).write_text(text, encoding="utf-8")
    defines = [
        f'-DAM_LOOP_HEADER="am_{sid}_loop.h"',
        f"-DAMS(x)=am_{sid}_##x",
        f"-DAMSU(x)=AM_{sid.upper()}_##x",
        f"-I{directory}",
    ]
    return defines, [directory / f"am_{sid}_loop.c", directory / f"am_{sid}_reference.c"]


def build(compiler, out, files, defines=()):
    require(shutil.which(compiler) is not None, compiler)
    command = [
        compiler,
        "-std=c99",
        "-g",
        "-O1",
        "-Wall",
        "-Wextra",
        "-Werror",
        *SANITIZE,
        *defines,
        f"-I{GENERATED}",
        f"-I{RUNTIME}",
        *map(str, files),
        "-lm",
        "-o",
        str(out),
    ]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return out


def corpus():
    return sorted(str(p) for p in (FUZZ / "corpus").rglob("*") if p.is_file())


CASES = [(c, r, "double") for c in ("gcc", "clang") for r in ROBOTS]
CASES += [(c, "paper", "float") for c in ("gcc", "clang")]


@pytest.mark.parametrize("compiler,name,precision", CASES)
def test_every_entry_point_is_sanitizer_clean(tmp_path, compiler, name, precision):
    step_defines, step_sources = step_family(name, tmp_path)
    defines = (
        robot_defines(name) + step_defines + (["-DAM_USE_FLOAT"] if precision == "float" else [])
    )
    files = [FUZZ / "driver.c", *sources(name), *step_sources]
    exe = build(compiler, tmp_path / "driver", files, defines)
    result = subprocess.run(
        [str(exe), "300", *corpus()], capture_output=True, text=True, env=ENV, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "runtime error" not in result.stderr and "ERROR: AddressSanitizer" not in result.stderr
    counts = {
        line.split()[0]: (int(line.split()[1]), int(line.split()[2]))
        for line in result.stdout.splitlines()
    }
    assert sorted(counts) == sorted(FAMILIES + (["step"] if name in SCENARIOS else []))
    for family, (tried, accepted) in counts.items():  # both halves of every contract reached
        assert tried >= 300 and 0 < accepted < tried, (family, tried, accepted)


def test_the_driver_catches_a_broken_contract(tmp_path):
    """The driver is not a no-op: a controller that accepts a NaN gain (the finding the harness
    made, fixed in templates/c/control.c.j2) aborts it."""
    broken = tmp_path / "broken.c"
    text = (GENERATED / "am_paper_control.c").read_text()
    check = "|| !am_all_finite(gains->Gamma, NXI)"
    assert check in text
    broken.write_text(text.replace(check, "|| 0"))
    files = [FUZZ / "driver.c", GENERATED / "am_paper.c", broken, *sources("paper")[2:]]
    exe = build("gcc", tmp_path / "driver", files, robot_defines("paper"))
    result = subprocess.run([str(exe), "300"], capture_output=True, text=True, env=ENV, timeout=600)
    assert result.returncode != 0 and "contract broken: kinematic" in result.stderr


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_example_is_sanitizer_clean(tmp_path, compiler):
    files = [ROOT / "examples" / "position_hold.c", *sources("paper")]
    exe = build(compiler, tmp_path / "example", files)
    result = subprocess.run([str(exe)], capture_output=True, text=True, env=ENV, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert float(result.stdout.split("position error")[1].split()[0]) < 0.01


def test_fuzz_harnesses_on_the_seed_corpus(tmp_path):
    """Every libFuzzer harness for 2 s from tests/fuzz/corpus (the README's command with
    SECONDS_EACH; the long runs are tests/fuzz/fuzz.sh 1000000)."""
    require(shutil.which("clang") is not None, "clang")
    probe = tmp_path / "probe.c"
    probe.write_text(
        "#include <stdint.h>\n#include <stddef.h>\n"
        "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\n"
        "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n)"
        " { (void)d; (void)n; return 0; }\n"
    )
    linked = subprocess.run(
        ["clang", "-fsanitize=fuzzer,address,undefined", str(probe), "-o", str(tmp_path / "probe")],
        capture_output=True,
        text=True,
    )
    require(linked.returncode == 0, "the libFuzzer runtime (clang -fsanitize=fuzzer)")
    amgen = Path(sys.executable).with_name("amgen")  # writes the step family's scenario C
    env = dict(ENV, OUT=str(tmp_path / "fuzz"), SECONDS_EACH="2", AMGEN=str(amgen))
    result = subprocess.run(
        ["bash", str(FUZZ / "fuzz.sh"), "0"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    lines = [line for line in result.stdout.splitlines() if line.startswith("fuzz ")]
    assert [line.split()[1].rstrip(":") for line in lines] == [*FAMILIES, "step"]
    assert all(int(line.split()[2]) > 100 for line in lines), lines


EIGEN_CASES = [(c, r) for c in ("g++", "clang++") for r in ROBOTS]


@pytest.mark.parametrize("compiler,name", EIGEN_CASES)
def test_cpp_binding_is_sanitizer_clean(tmp_path, compiler, name):
    """The C++/Eigen header through the native binding (what the cpp backend loads), driven by
    tests/fuzz/driver_eigen.cpp on hostile states and parameters; the output buffer is exactly the
    manifest's size, so an overrun is an ASan finding."""
    import numpy as np

    from amgen.checks.backends import parameter_vector
    from amgen.codegen.manifest import state_outputs
    from amgen.model.parameters import resolve_parameters
    from amgen.runtime import build as runtime_build

    require(shutil.which(compiler) is not None, compiler)
    prefix = runtime_build.eigen_prefix()
    require(prefix is not None, "Eigen (the cmeel prefix of the pin package)")
    desc = load_description(DESCRIPTIONS[name])
    (tmp_path / "eigen_binding.cpp").write_text(runtime_build.binding_source(), encoding="utf-8")
    values = parameter_vector(desc, resolve_parameters(desc, None))
    (tmp_path / "params.txt").write_text(" ".join(repr(float(v)) for v in values))
    outputs = sum(int(np.prod(shape)) for *_, shape in state_outputs(desc.n, 4))  # 4 task outputs
    command = [
        compiler,
        "-std=c++14",
        "-g",
        "-O1",
        "-Wall",
        "-Wextra",
        "-Werror",
        *SANITIZE,
        f'-DAM_ROBOT_HEADER="am_{name}.hpp"',
        f"-DAM_ROBOT={name}",
        f"-DAM_OUTPUTS={outputs}",
        f"-I{tmp_path}",
        f"-I{ROOT / 'generated' / 'cpp'}",
        f"-I{prefix / 'include' / 'eigen3'}",
        str(FUZZ / "driver_eigen.cpp"),
        "-o",
        str(tmp_path / "driver"),
    ]
    compiled = subprocess.run(command, capture_output=True, text=True)
    assert compiled.returncode == 0, compiled.stderr[-3000:]
    result = subprocess.run(
        [str(tmp_path / "driver"), "2000", str(tmp_path / "params.txt")],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    runs, accepted = map(int, result.stdout.split())
    assert runs == 2000 and 0 < accepted < runs  # both halves of the contract reached
