"""Rendering of the IR through the jinja2 templates, and atomic writing of ``generated/``.

``render_robot`` returns ``{relative path: text}`` for one robot; ``render_tree`` (from derived
models) and ``generate_tree`` (from descriptions, one process per robot) add the files shared by
all robots. Nothing touches the disk until every file has rendered, and
``write_tree`` then replaces the output directory in one rename.
"""

from __future__ import annotations

import difflib
import os
import re
import shutil
import tempfile
from pathlib import Path

import jinja2
import sympy as sp

from amgen import memory, progress, resources
from amgen.collector import symbolic_work
from amgen.model.description import GAIN_NAMES
from amgen.model.parameters import parameter_rules
from amgen.parallel import process_pool

from .ir import FunctionIR, ModelIR, ScForm, model_ir_and, sc_form
from .manifest import PLANT_FUNCTIONS, SC_FORMS
from .parts import Layout, layout
from .printers import Spellings
from .structs import CONTROL_STRUCTS
from .templating import environment

# --------------------------------------------------------------------------------------------
# Template context


def _ops_text(ops) -> str:
    order = ["add", "mul", "div", "sin", "cos", "sqrt"]
    parts = [f"{ops[k]} {k}" for k in order if ops.get(k)]
    parts += [f"{v} {k}" for k, v in sorted(ops.items()) if k not in order and v]
    return f"{sum(ops.values())} operations ({', '.join(parts) or 'none'})"


_PLACEHOLDER = re.compile(r"_P\d{4}")


def _parameter_placeholders(backend: str, ir: ModelIR) -> tuple[dict, dict]:
    """``({parameter symbol: placeholder symbol}, {placeholder name: its spelling in prepare})``.
    The placeholders (``_P0000``, ...) are the same in every backend, so SymPy orders the terms
    of ``prepare``'s sums and products alike in all of them and the constants round alike."""
    spell = {"c": "p->{}", "cpp": "p.{}", "python": "{}"}[backend]
    names = [(sym, sym.name) for sym in ir.model.symbols.scalars]
    for gain in GAIN_NAMES:
        names += [(sym, f"{gain}[{i}]") for i, sym in enumerate(ir.model.symbols.gains[gain])]
    placeholders = {sym: sp.Symbol(f"_P{i:04d}", real=True) for i, (sym, _) in enumerate(names)}
    spelled = {f"_P{i:04d}": spell.format(name) for i, (_, name) in enumerate(names)}
    return placeholders, spelled


def _expressions(fn: FunctionIR) -> list:
    return [a.expr for a in fn.temporaries] + [e for o in fn.outputs for e in o.entries]


def _uses_constants(fn: FunctionIR) -> bool:
    return _uses(fn, "k")


def _uses(fn: FunctionIR, array: str) -> bool:
    return any(s.name.startswith(array + "[") for e in _expressions(fn) for s in e.free_symbols)


# The inputs of a Python sc form read as locals, one per entry (``mu3`` for ``mu[3]``, unpacked
# once at the top): each later read is then a local's load, not a subscript (CPython spends
# about as much on a subscript as on a float operation). ``q`` stays subscripted: the plant's
# RK4 passes its whole state ``[q, mu]`` as ``q``.
UNPACKED_INPUTS = ("qdot", "mu", "mu_ref")
_UNPACKED_ENTRY = re.compile(r"\b(" + "|".join(UNPACKED_INPUTS) + r")\[(\d+)\]")


def _unpacked(fn: FunctionIR, n: int) -> list[tuple[list[str], str]]:
    """The Python sc form's unpackings ``(targets, input)``: each of its inputs in
    :data:`UNPACKED_INPUTS` that it reads, ``_`` for the entries it does not."""
    names = {s.name for e in _expressions(fn) for s in e.free_symbols}
    return [
        ([f"{array}{i}" if f"{array}[{i}]" in names else "_" for i in range(n)], array)
        for array in UNPACKED_INPUTS
        if array in fn.spec.inputs and _uses(fn, array)
    ]


def _sc_context(form: ScForm, backend: str, spellings: Spellings, n: int) -> dict:
    """A function's sc form (``manifest.SC_FORMS``, :func:`amgen.codegen.ir.sc_form`): its
    temporaries and outputs as printed (in Python, :data:`UNPACKED_INPUTS` read as locals), the
    coordinates it reads from ``sc``, the inputs it leaves unused, and its operation count."""
    fn = form.function
    python = backend == "python"

    def text(e) -> str:
        printed = spellings.text(e, backend)
        return _UNPACKED_ENTRY.sub(r"\1\2", printed) if python else printed

    return dict(
        unpacked=_unpacked(fn, n) if python else [],
        temporaries=[(a.target, text(a.expr)) for a in fn.temporaries],
        outputs=[
            dict(
                name=o.name, size=o.rows * o.cols, cols=o.cols, entries=[text(e) for e in o.entries]
            )
            for o in fn.outputs
        ],
        angles=list(form.angles),
        unused_inputs=[name for name in fn.spec.inputs + ("sc",) if not _uses(fn, name)],
        ops=_ops_text(fn.ops),
    )


def _function_context(
    fn: FunctionIR,
    form: ScForm | None,
    cut: Layout | None,
    backend: str,
    spellings: Spellings,
    n: int,
) -> dict:
    outputs = []
    for out in fn.outputs:
        entries = [
            (i, divmod(i, out.cols), spellings.text(e, backend)) for i, e in enumerate(out.entries)
        ]
        sparse = out.zero_count * 2 > len(out.entries)
        outputs.append(
            dict(
                name=out.name,
                rows=out.rows,
                cols=out.cols,
                size=out.rows * out.cols,
                is_vector=out.cols == 1,
                sparse=sparse,
                entries=[
                    (i, rc, text)
                    for i, rc, text in entries
                    if not (sparse and text in ZERO[backend])
                ],
                all_entries=[text for _, _, text in entries],  # row-major, zeros included
                doc=next(o.doc for o in fn.spec.outputs if o.name == out.name),
            )
        )
    temporaries = [(a.target, spellings.text(a.expr, backend)) for a in fn.temporaries]
    return dict(
        name=fn.spec.name,
        summary=fn.spec.summary,
        equations=fn.spec.equations,
        inputs=fn.spec.inputs,
        ops=_ops_text(fn.ops),
        temporaries=temporaries,
        n_temporaries=len(fn.temporaries),
        outputs=outputs,
        uses_k=_uses_constants(fn),
        batch=bool(fn.spec.inputs) and len(fn.spec.outputs) > 1,  # a C ..._batch entry point
        unused_inputs=[name for name in fn.spec.inputs if not _uses(fn, name)],
        sc=_sc_context(form, backend, spellings, n) if form else None,
        parts=_parts_context(fn, cut, temporaries, outputs) if cut and backend != "python" else [],
        work_slots=cut.slots if cut else 0,
    )


_TEMPORARY = re.compile(r"\bt\d+\b")


def _parts_context(fn: FunctionIR, cut: Layout, temporaries: list, outputs: list) -> list[dict]:
    """The parts of a function cut by :func:`amgen.codegen.parts.layout`, as printed: blocks of
    consecutive temporaries (``slot``: where a later part reads it, else None) and of
    consecutive entries of one output (a sparse output's zeros left out, as in one function),
    each temporary of an earlier part read as its slot ``w[...]`` of the work array."""
    kept = [{i for i, _, _ in out["entries"]} for out in outputs]
    contexts = []
    for part in cut.parts:
        blocks: list[dict] = []
        texts = []
        for kind, i in part.statements:
            if kind >= 0 and i not in kept[kind]:
                continue
            output = outputs[kind] if kind >= 0 else dict(name=None, is_vector=True)
            if not blocks or blocks[-1]["output"] != output["name"]:
                blocks.append(
                    dict(output=output["name"], is_vector=output["is_vector"], statements=[])
                )
            if kind < 0:
                target, printed = temporaries[i]
                texts.append(_from_work(printed, part.reads))
                blocks[-1]["statements"].append((target, texts[-1], part.carried.get(target)))
            else:
                texts.append(_from_work(outputs[kind]["all_entries"][i], part.reads))
                blocks[-1]["statements"].append((i, divmod(i, outputs[kind]["cols"]), texts[-1]))
        arrays = {m[1] for t in texts for m in _ARRAY.finditer(t)}
        written = {b["output"] for b in blocks}
        contexts.append(
            dict(
                ops=_ops_text(part.ops),
                blocks=blocks,
                uses_k="k" in arrays,
                uses_w="w" in arrays or bool(part.carried),
                unused_inputs=[name for name in fn.spec.inputs if name not in arrays],
                unused_outputs=[o["name"] for o in outputs if o["name"] not in written],
            )
        )
    return contexts


_ARRAY = re.compile(r"\b(\w+)\[")


def _from_work(printed: str, reads: dict[str, int]) -> str:
    """``printed`` with each temporary of ``reads`` read from its slot of the work array."""
    return _TEMPORARY.sub(lambda m: f"w[{reads[m[0]]}]" if m[0] in reads else m[0], printed)


ZERO = {"c": ("AM_REAL(0.0)",), "cpp": ("Scalar(0.0)",), "python": ("0.0",)}


def _prepared_context(ir: ModelIR, backend: str, spellings: Spellings) -> dict:
    """``prepare``'s code with the parameters as placeholders that every backend shares
    (:func:`_parameter_placeholders`), printed once for all backends (``spellings``), then
    spelled: the same order of operations, so the C, C++ and Python constants are equal to the
    last bit."""
    placeholders, spelled = _parameter_placeholders(backend, ir)

    def text(e):
        printed = spellings.text(e.xreplace(placeholders), backend)
        return _PLACEHOLDER.sub(lambda m: spelled[m.group(0)], printed)

    return dict(
        temporaries=[(a.target, text(a.expr)) for a in ir.prepared.temporaries],
        constants=[
            (text(c), spellings.text(s, "python"))
            for c, s in zip(ir.prepared.constants, ir.prepared.sources)
        ],
        ops=_ops_text(ir.prepared.ops),
    )


def _source_name(path: Path) -> str:
    """How a banner names the description: ``robots/<name>.toml`` for a bundled one."""
    bundled = path.resolve().parent == resources.robots()
    return f"robots/{path.name}" if bundled else path.name


def robot_context(
    ir: ModelIR,
    backend: str,
    spellings: Spellings,
    forms: dict[str, ScForm],
    layouts: dict[str, Layout | None],
) -> dict:
    """The template context of one robot in one backend (``spellings``, shared between the
    backends, prints each expression once; ``forms``: the sc forms, :func:`sc_forms`;
    ``layouts``: the functions' parts, :func:`amgen.codegen.parts.layout`)."""
    desc = ir.model.description
    rules = parameter_rules(desc)
    params = [
        dict(
            name=p.name,
            unit=p.unit,
            doc=p.doc,
            rule=rules[p.name],
            is_vector=p.is_vector,
            default=list(p.default) if p.is_vector else p.default,
        )
        for p in desc.parameters
    ]
    functions = [
        _function_context(
            fn, forms.get(fn.spec.name), layouts[fn.spec.name], backend, spellings, desc.n
        )
        for fn in ir.functions
    ]
    return dict(
        RULE_CODES={"finite": 0, ">= 0": 1, "> 0": 2},
        robot=desc.name,
        prefix=f"am_{desc.name}",
        PREFIX=f"AM_{desc.name.upper()}",
        summary=desc.summary,
        source=_source_name(desc.path),
        n=desc.n,
        m=len(ir.model.xi),
        nk=len(ir.prepared.constants),
        theta=[
            dict(name=name, row=row, source=spellings.text(expr, "python"))
            for name, row, expr in zip(
                ir.model.regressor.names, ir.model.regressor.rows, ir.model.regressor.theta
            )
        ],
        coordinates=desc.coordinates,
        velocities=desc.velocities,
        params=params,
        scalar_params=[p for p in params if not p["is_vector"]],
        gains=[p for p in params if p["is_vector"]],
        prepared=_prepared_context(ir, backend, spellings),
        functions=functions,
        sc_angles=sorted({i for f in functions if f["sc"] for i in f["sc"]["angles"]}),
        structs=CONTROL_STRUCTS,
        sc_forms=list(SC_FORMS),
        plant_functions=PLANT_FUNCTIONS,
        total_ops=sum(fn.op_total for fn in ir.functions),
    )


# --------------------------------------------------------------------------------------------
# Files

ROBOT_FILES = (
    ("c/robot.h.j2", "c", "c/am_{robot}.h"),
    ("c/robot.c.j2", "c", "c/am_{robot}.c"),
    ("cpp/robot.hpp.j2", "cpp", "cpp/am_{robot}.hpp"),
    ("python/robot.py.j2", "python", "python/am_{robot}.py"),
    ("c/lanes.h.j2", "c", "c/am_{robot}_lanes.h"),
    ("c/control.h.j2", "c", "c/am_{robot}_control.h"),
    ("c/control.c.j2", "c", "c/am_{robot}_control.c"),
    ("python/control.py.j2", "python", "python/am_{robot}_control.py"),
    ("python/ctypes.py.j2", "python", "python/am_{robot}_ctypes.py"),
)


def sc_forms(ir: ModelIR) -> dict[str, ScForm]:
    """The sc forms of the robot's functions (``manifest.SC_FORMS``), shared by the backends."""
    n = ir.model.description.n
    return {
        fn.spec.name: sc_form(fn, n, SC_FORMS[fn.spec.name])
        for fn in ir.functions
        if fn.spec.name in SC_FORMS
    }


def render_robot(ir: ModelIR, env: jinja2.Environment, spellings: Spellings) -> dict[str, str]:
    forms = sc_forms(ir)
    layouts = {fn.spec.name: layout(fn) for fn in ir.functions}
    contexts = {
        backend: robot_context(ir, backend, spellings, forms, layouts)
        for backend in {b for _, b, _ in ROBOT_FILES}
    }
    files = {}
    for template, backend, target in ROBOT_FILES:
        files[target.format(robot=ir.model.name)] = env.get_template(template).render(
            template=template, **contexts[backend]
        )
    return files


def _printed(ir: ModelIR) -> list:
    """The expressions that every backend prints of the functions (temporaries and outputs),
    theta and the sources of the prepared constants (their comments)."""
    return [
        *(
            e
            for fn in ir.functions
            for e in [a.expr for a in fn.temporaries]
            + [e for out in fn.outputs for e in out.entries]
        ),
        *ir.model.regressor.theta,
        *ir.prepared.sources,
    ]


@symbolic_work()
def robot_files(model, env: jinja2.Environment | None = None, workers: int = 1) -> dict[str, str]:
    """The files of one robot, its identifiability report and, for the robot whose equations the
    paper prints, the derivation audit (the functions' CSE in ``workers`` processes, the same
    files)."""
    desc = model.description
    with memory.budget(f"{desc.path}: robot {desc.name!r}: its code is too large to generate"):
        return _robot_files(model, env or environment(), workers)


def _robot_files(model, env: jinja2.Environment, workers: int) -> dict[str, str]:
    from amgen.codegen import audit

    # the identifiability's numbers while the functions' workers compute (this process waits)
    ir, info = model_ir_and(model, workers, lambda: _identifiability_info(model))
    spellings = Spellings()  # theta is printed in the code and in the report
    if workers > 1:
        spellings.print_ahead(_printed(ir), workers)
    files = render_robot(ir, env, spellings)
    files[f"docs/identifiability_{model.name}.md"] = _identifiability(model, info, env, spellings)
    if audit.applies_to(model):
        files[f"docs/audit_{model.name}.md"] = env.get_template("docs/audit.md.j2").render(
            template="docs/audit.md.j2", **audit.audit_context(model)
        )
    return files


def _identifiability_info(model) -> dict:
    """The regressor's identifiability at the description's default parameters
    (:func:`amgen.derive.regressor.identifiability`), each null direction without the
    components that are zero at three decimals."""
    from amgen.derive.regressor import identifiability

    from amgen.model.parameters import parameter_vector

    desc = model.description
    info = identifiability(model.regressor, model.symbols, parameter_vector(desc, desc.defaults()))
    info["null_directions"] = [{k: v for k, v in d.items() if v} for d in info["null_directions"]]
    return info


def _identifiability(model, info: dict, env, spellings: Spellings) -> str:
    """The identifiability report: ``info`` (:func:`_identifiability_info`) and theta."""
    desc = model.description
    theta = [
        dict(name=n, row=r, source=spellings.text(t, "python"))
        for n, r, t in zip(model.regressor.names, model.regressor.rows, model.regressor.theta)
    ]
    return env.get_template("docs/identifiability.md.j2").render(
        template="docs/identifiability.md.j2",
        robot=model.name,
        theta=theta,
        info=info,
        velocities=desc.velocities,
    )


def _tree(parts, names, env) -> dict[str, str]:
    files = {}
    for part in parts:
        files.update(part)
    files["__init__.py"] = env.get_template("python/package_init.py.j2").render(
        template="python/package_init.py.j2"
    )
    files["CMakeLists.txt"] = env.get_template("cmake/CMakeLists.txt.j2").render(
        template="cmake/CMakeLists.txt.j2", robots=sorted(names)
    )
    return dict(sorted(files.items()))


def render_tree(models, workers: int = 1) -> dict[str, str]:
    """Every generated file for these models (RobotModel objects), keyed by relative path (each
    robot's CSE in ``workers`` processes, the same files)."""
    env = environment()
    return _tree([robot_files(m, env, workers) for m in models], [m.name for m in models], env)


def _derive_and_render(path: str, workers: int = 1) -> dict[str, str]:
    from amgen.derive import derive_model

    from amgen.model.description import load_description

    return robot_files(derive_model(load_description(path), workers), workers=workers)


def _expected_cost(desc) -> tuple[int, bool]:
    """A size for ordering the work: the derivation's cost grows with the joints and the rigid
    bodies, and the paper robot's audit adds to it (the bundled robots in a worker on
    2026-12-22: hextilt 4.6 s, arm4dof 2.4, paper 0.95, borinot 0.75, hexacopter-flight 0.7).
    With the smallest last, the two processes of ``generate`` end close together."""
    from amgen.codegen.audit import AUDITED_ROBOT

    return len(desc.joints) + len(desc.bodies()), desc.name == AUDITED_ROBOT


def generate_tree(descriptions, workers: int = 2) -> dict[str, str]:
    """Like :func:`render_tree` from descriptions, deriving the robots in ``workers`` parallel
    processes, the biggest first (so that the longest job does not start last); the tree is the
    same in any order. One robot alone splits its own derivation and CSE between ``workers``
    processes (:func:`amgen.parallel.forked_map`; the same files). With several, each robot stays
    in one process: splitting the biggest as well ran three processes on two cores, 0.3 s slower
    for the bundled five."""
    ordered = sorted(descriptions, key=_expected_cost, reverse=True)
    paths, names = [str(d.path) for d in ordered], [d.name for d in ordered]
    if workers > 1 and len(paths) > 1:
        together = "amgen generate of the robots " + ", ".join(map(repr, names))
        with memory.budget(together), process_pool(min(workers, len(paths))) as pool:
            parts = _tracked(names, pool.map(_derive_and_render, paths))
    else:
        parts = _tracked(names, (_derive_and_render(path, workers) for path in paths))
    return _tree(parts, names, environment())


def _tracked(names: list[str], parts) -> list:
    """``parts`` (one per robot, in order) as they come, each a step of the ``generate`` bar that
    names the robot just derived and rendered."""
    done = progress.track(
        zip(names, parts), len(names), "generate: derive, render", "robot", lambda item: item[0]
    )
    return [part for _, part in done]


def default_output() -> Path:
    """Where ``amgen generate`` writes without ``--out``: the repository's ``generated/`` in a
    checkout; ``./generated`` when installed (the package's own copy is not for writing)."""
    root = resources.checkout()
    return root / "generated" if root else Path("generated")


def write_tree(files: dict[str, str], out: Path) -> None:
    """Replace ``out`` by exactly ``files``, atomically (a rename of a fully written sibling)."""
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    staging.chmod(0o755)
    try:
        for rel, text in files.items():
            path = staging / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        old = None
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
        os.replace(staging, out)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def diff_tree(files: dict[str, str], out: Path) -> str:
    """A unified diff from the tree on disk to ``files`` ('' when identical)."""
    out = Path(out)
    on_disk = (
        {
            p.relative_to(out).as_posix(): p
            for p in out.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts
        }
        if out.exists()
        else {}
    )
    chunks = []
    for rel in sorted(set(files) | set(on_disk)):
        old = on_disk[rel].read_text(encoding="utf-8") if rel in on_disk else ""
        new = files.get(rel, "")
        if old != new:
            chunks.extend(
                difflib.unified_diff(
                    old.splitlines(True),
                    new.splitlines(True),
                    f"a/{rel}" if rel in on_disk else "/dev/null",
                    f"b/{rel}" if rel in files else "/dev/null",
                )
            )
    return "".join(chunks)
