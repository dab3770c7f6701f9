"""The package's imports point one way, along the pipeline (issue #7): description -> derivation ->
code generation -> build/load -> checks, with control and identification on top and never
importing each other; nothing imports the CLI. Every import counts, also those inside functions."""

import ast
from pathlib import Path

import pytest

from amgen import resources

# Layer of each part of the package; a module may import its own part and lower layers only.
LAYERS = {
    "errors": 0,
    "resources": 0,
    "interning": 0,
    "limits": 1,
    "atomic": 1,
    "progress": 1,
    "parallel": 1,
    "collector": 1,
    "memory": 2,
    "model": 2,
    "derive": 3,
    "codegen": 4,
    "runtime": 5,
    "logs": 5,
    "checks": 6,
    "control": 7,
    "identification": 7,
    "api": 8,
    "cli": 9,
}


def sources():
    root = resources.checkout()
    if root is None:
        pytest.skip("not a checkout")
    files = {
        p: "amgen." + ".".join(p.relative_to(root / "amgen").with_suffix("").parts)
        for p in (root / "amgen").rglob("*.py")
    }
    files.update({p: "amgen.derive." + p.stem for p in (root / "derive").glob("*.py")})
    return files


def part(module: str) -> str | None:
    """The part of the package a dotted module name belongs to (None: outside amgen)."""
    names = module.split(".")
    if names[0] != "amgen":
        return None
    return names[1] if len(names) > 1 else "api"  # `from amgen import x`: the package's API


def imports(path: Path, module: str):
    """(imported module, line) of every import in a file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            target = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            if target in PACKAGES:  # `from amgen.runtime import build`: amgen.runtime.build
                for alias in node.names:
                    yield f"{target}.{alias.name}", node.lineno
            else:
                yield target, node.lineno


PACKAGES = {
    "amgen",
    "amgen.model",
    "amgen.codegen",
    "amgen.runtime",
    "amgen.checks",
    "amgen.control",
    "amgen.identification",
    "amgen.derive",
}


def violations():
    found = []
    for path, module in sources().items():
        own = "api" if module == "amgen.__init__" else part(module)
        for target, line in imports(path, module):
            other = part(target)
            if other is None or other == own or target == "amgen.__version__":
                continue  # outside amgen, the same part, or the package's version constant
            if other not in LAYERS or LAYERS[other] >= LAYERS[own]:
                found.append(f"{path.name}:{line}: {module} ({own}) imports {target} ({other})")
    return found


def test_imports_follow_the_pipeline():
    assert violations() == []


def test_the_checker_sees_a_violation(tmp_path):
    """The check can fail: a control module importing identification is reported."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from amgen.identification.fit import identify\n")
    found = [t for t, _ in imports(bad, "amgen.control.bad")]
    assert "amgen.identification.fit" in found
    assert LAYERS[part("amgen.identification.fit")] >= LAYERS[part("amgen.control.bad")]


def test_c_runtime_includes_nothing_generated():
    runtime = resources.c_runtime()
    generated = {p.name for p in (resources.generated() / "c").glob("*.h")}
    for source in list(runtime.glob("*.c")) + list(runtime.glob("*.h")):
        for line in source.read_text().splitlines():
            if line.startswith("#include"):
                name = line.split()[1].strip('"<>')
                assert name not in generated and not name.startswith("am_paper"), (source, line)
