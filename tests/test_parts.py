"""Functions in parts (``amgen/codegen/parts.py``): the paper robot rendered with every function
above 100 operations cut into parts of at most 60, so that every kind of function (several
outputs, sparse outputs, the unrolled solve of forward dynamics) is cut; the bundled robots'
functions stay whole (``generated/`` is checked by ``amgen generate --check``)."""

import re
import shutil
import subprocess

import numpy as np
import pytest
from amgen.derive import derive_model
from conftest import benchmark_script
from test_op_counts import functions_c, functions_cpp

from amgen import resources
from amgen.checks import verify
from amgen.checks.backends import backend
from amgen.codegen import parts
from amgen.codegen.emit import render_tree, write_tree
from amgen.codegen.ir import count_ops, model_ir
from amgen.model.description import load_description
from amgen.runtime import loader

SPLIT_OPS, PART_OPS = 100, 60


@pytest.fixture(scope="module")
def small_parts():
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(parts, "SPLIT_OPS", SPLIT_OPS)
        patch.setattr(parts, "PART_OPS", PART_OPS)
        yield


@pytest.fixture(scope="module")
def cut(small_parts, tmp_path_factory):
    """The paper robot as a description of its own (not the bundled one, whose tree is
    ``generated/``), its tree rendered in small parts and registered as its generated tree."""
    directory = tmp_path_factory.mktemp("cut")
    shutil.copy(resources.robots() / "paper.toml", directory / "paper.toml")
    desc = load_description(directory / "paper.toml")
    files = render_tree([derive_model(desc)])
    write_tree(files, directory / "tree")
    loader._TREES[desc] = directory / "tree"
    yield desc, files, directory / "tree"
    del loader._TREES[desc]


def test_each_statement_once_in_order_and_within_the_budget(small_parts, paper):
    ir = model_ir(derive_model(paper))
    cut_functions = set()
    for fn in ir.functions:
        layout = parts.layout(fn)
        if fn.op_total <= SPLIT_OPS:
            assert layout is None, fn.spec.name
            continue
        cut_functions.add(fn.spec.name)
        statements = [s for part in layout.parts for s in part.statements]
        expected = [(-1, i) for i in range(len(fn.temporaries))] + [
            (o, i) for o, out in enumerate(fn.outputs) for i in range(len(out.entries))
        ]
        assert sorted(statements) == sorted(expected), fn.spec.name
        temporaries = [i for kind, i in statements if kind < 0]
        assert temporaries == sorted(temporaries), "the temporaries keep their order"
        for part in layout.parts:
            assert sum(part.ops.values()) <= PART_OPS or len(part.statements) == 1
        assert sum((part.ops for part in layout.parts), start=count_ops([])) == fn.ops
    # several outputs, a sparse one among them; the unrolled solve; a sparse regressor
    assert {"fused_terms", "joint_space_terms", "forward_dynamics", "regressor"} <= cut_functions


def test_every_read_finds_its_value_in_the_work_array(small_parts, paper):
    """Each temporary an earlier part defines is read from the slot it was stored in, and no
    other temporary overwrites that slot before its last read."""
    ir = model_ir(derive_model(paper))
    for fn in ir.functions:
        layout = parts.layout(fn)
        if layout is None:
            continue
        defined_in = {
            fn.temporaries[i].target: p
            for p, part in enumerate(layout.parts)
            for kind, i in part.statements
            if kind < 0
        }
        holder = {}  # slot -> the temporary stored there last
        for p, part in enumerate(layout.parts):
            for name, slot in part.reads.items():
                assert defined_in[name] < p and holder[slot] == name, (fn.spec.name, name)
            for name, slot in part.carried.items():
                assert 0 <= slot < layout.slots
                holder[slot] = name
        read = {name for part in layout.parts for name in part.reads}
        carried = {name for part in layout.parts for name in part.carried}
        assert read == carried, "a value is carried exactly when a later part reads it"


def test_parts_change_no_bit(cut, paper):
    """The cut C and C++ equal the generated Python and the C of the whole functions to the
    last bit, every output of every function, at random parameters and 30 random states."""
    desc, _, _ = cut
    rng = np.random.default_rng(11)
    values = verify.random_parameters(desc, rng)
    engines = {name: backend(name, desc, values) for name in ("python", "c", "cpp")}
    engines["c whole"] = backend("c", paper, values)
    for q, mu in verify.random_states(desc, 30, rng):
        command = rng.uniform(-1, 1, desc.n)
        outputs = {name: engine.evaluate(q, mu, command) for name, engine in engines.items()}
        for key, value in outputs["c whole"].items():
            for other in ("python", "c", "cpp"):
                assert np.array_equal(np.asarray(value), np.asarray(outputs[other][key])), (
                    other,
                    key,
                )


def test_cut_code_is_clean_under_compilers_and_cppcheck(cut, tmp_path):
    """The firmware's warning flags (``templates/firmware/CMakeLists.txt.j2``) with gcc and
    clang, and cppcheck as ``test_c_code.py`` runs it, in double and float, and with the work
    arrays in static storage."""
    _, _, tree = cut
    source, include = str(tree / "c" / "am_paper.c"), f"-I{resources.c_runtime()}"
    flags = ["-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow"]
    flags += ["-Wdouble-promotion", "-Werror"]
    cppcheck = ["cppcheck", "--enable=warning,style,portability,performance", "--std=c99"]
    cppcheck += ["--quiet", "--error-exitcode=1", include]
    for tool in ("gcc", "clang", "cppcheck"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} is not installed (.ci/run installs it)")
    for defines in (["-UAM_USE_FLOAT"], ["-DAM_USE_FLOAT"], ["-DAM_USE_FLOAT", "-DAM_STATIC_WORK"]):
        for command in (
            [compiler, *flags, *defines, include, "-c", source, "-o", str(tmp_path / "x.o")]
            for compiler in ("gcc", "clang")
        ):
            result = subprocess.run(command, capture_output=True, text=True)
            assert result.returncode == 0, result.stderr
        result = subprocess.run([*cppcheck, *defines, source], capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr


def test_a_static_work_array_leaves_the_stack(cut, tmp_path):
    """``-DAM_STATIC_WORK`` moves each cut function's work array off the stack (for a
    microcontroller's small stack; icub's regressor carries 61 kB): GCC's ``-fstack-usage`` frame
    of every function that has one is smaller by at least the array with it, and small."""
    _, _, tree = cut
    source = (tree / "c" / "am_paper.c").read_text(encoding="utf-8")
    carried = {
        name: int(slots)
        for slots, name in re.findall(
            r"w carries (\d+) temporaries[^\n]*\*/\n[^\n]*?\b(am_paper_\w+)\(", source
        )
    }
    assert len(carried) >= 3 and all(slots > 0 for slots in carried.values())
    frames = {}
    for defines in ([], ["-DAM_STATIC_WORK"]):
        objects = tmp_path / ("static" if defines else "stack")
        objects.mkdir()
        command = ["gcc", "-std=c99", "-O2", "-fstack-usage", *defines]
        command += [f"-I{resources.c_runtime()}", "-c", str(tree / "c" / "am_paper.c")]
        subprocess.run(command, cwd=objects, check=True, capture_output=True)
        usage = (objects / "am_paper.su").read_text(encoding="utf-8")
        frames[bool(defines)] = {
            name: int(size) for name, size in re.findall(r":(am_paper_\w+)\t(\d+)\t", usage)
        }
    for name, slots in carried.items():  # double: 8 bytes a slot
        assert frames[False][name] - frames[True][name] >= 8 * slots, (name, slots, frames)
        assert frames[True][name] <= 128, name  # saved registers and the parts' arguments


@pytest.mark.parametrize("functions", [functions_c, functions_cpp])
def test_op_counts_of_the_parts_add_up(cut, functions):
    """Each part's comment counts its body, and each cut function's comment counts the bodies
    of its parts (the counter of ``test_op_counts.py``, which reads a call of a part as the
    part's operations)."""
    _, files, _ = cut
    found = functions("paper", read=files.__getitem__)
    part_names = [name for _, name, _, _ in found if "_part" in name]
    assert len(part_names) >= 20
    wrong = [(name, said, counted) for _, name, said, counted in found if said != counted]
    assert not wrong


def test_the_benchmarks_read_a_cut_functions_op_count(cut):
    """``scaling.stated_ops`` (the tables of ``urdf_arms.py`` and ``scaling.py``) once stopped
    at the second line of a cut function's comment."""
    _, _, tree = cut
    stated_ops = benchmark_script("scaling").stated_ops
    for function in ("regressor", "fused_terms"):
        assert stated_ops(tree, "paper", function) == stated_ops(
            resources.generated(), "paper", function
        )
