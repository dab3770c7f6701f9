"""Building generated C/C++ with CMake into a cache under ``build/amgen`` and loading it.

A build directory is keyed by a hash of the generated sources, the hand-written C (c_runtime/,
tests/native/, CMakeLists.txt) and the build options, so a rebuild happens only when something
changed. A file lock keeps parallel test workers from
building the same tree twice.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

from .codegen.emit import GENERATED, REPO, render_tree, write_tree
from .description import ROBOTS_DIR, RobotDescription
from .errors import AmgenInputError

CACHE = REPO / "build" / "amgen"


def tree_digest(tree: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(p for p in tree.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(path.relative_to(tree).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _is_bundled(desc: RobotDescription) -> bool:
    return desc.path.resolve().parent == ROBOTS_DIR and (GENERATED / "c" / f"am_{desc.name}.c").is_file()


_TREES: dict[RobotDescription, Path] = {}  # descriptions derived in this process


def generated_tree(desc: RobotDescription) -> Path:
    """The generated tree holding this robot: ``generated/`` for a bundled robot, else a cache
    (derived once per process and description)."""
    if _is_bundled(desc):
        return GENERATED
    if desc in _TREES and _TREES[desc].is_dir():
        return _TREES[desc]
    from amgen.derive import derive_model  # derivation only for robots that are not committed

    files = render_tree([derive_model(desc)])
    digest = hashlib.sha256("".join(k + v for k, v in files.items()).encode()).hexdigest()[:16]
    tree = CACHE / "trees" / f"{desc.name}-{digest}"
    if not tree.is_dir():
        write_tree(files, tree)
    _TREES[desc] = tree
    return tree


def python_module(desc: RobotDescription, name: str):
    """Import generated/python/<name>.py (or the cached tree's) under its own name, so that the
    generated modules can import each other (am_<robot>_control imports am_<robot>)."""
    path = generated_tree(desc) / "python" / f"{name}.py"
    loaded = sys.modules.get(name)
    if loaded is not None and getattr(loaded, "__file__", None) == str(path):
        return loaded
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def eigen_prefix() -> Path | None:
    """Eigen's CMake package from the ``cmeel-eigen`` wheel, if installed (else the system's)."""
    spec = importlib.util.find_spec("cmeel")
    if spec and spec.origin:
        prefix = Path(spec.origin).resolve().parent.parent / "cmeel.prefix"
        if (prefix / "share" / "eigen3").is_dir():
            return prefix
    return None


def build(tree: Path, precision: str = "double", compiler: str | None = None) -> Path:
    """Configure and build ``tree`` as shared libraries; return the build directory."""
    options = [f"-DAMGEN_GENERATED_DIR={tree}", "-DBUILD_SHARED_LIBS=ON", "-DCMAKE_BUILD_TYPE=Release",
               f"-DAMGEN_FLOAT={'ON' if precision == 'float' else 'OFF'}"]
    if compiler:
        options.append(f"-DCMAKE_C_COMPILER={compiler}")
    prefix = eigen_prefix()
    if prefix:
        options.append(f"-DCMAKE_PREFIX_PATH={prefix}")
    sources = [tree, REPO / "c_runtime", REPO / "tests" / "native"]  # and the top-level CMakeLists.txt
    digest = "".join(tree_digest(s) for s in sources) + (REPO / "CMakeLists.txt").read_text()
    key = hashlib.sha256((digest + " ".join(options)).encode()).hexdigest()[:16]
    directory = CACHE / f"cmake-{precision}-{key}"
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        stamp = directory / ".built"
        if not stamp.exists():
            _run(["cmake", "-S", str(REPO), "-B", str(directory), *options])
            _run(["cmake", "--build", str(directory), "--parallel", "2"])
            stamp.touch()
    return directory


def _run(command):
    if shutil.which(command[0]) is None:
        raise AmgenInputError(f"{command[0]} is not installed (needed to build the generated C code)")
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stdout}\n{result.stderr}")


def shared_library(directory: Path, target: str) -> Path:
    matches = sorted(directory.rglob(f"lib{target}.so")) + sorted(directory.rglob(f"lib{target}.dylib"))
    if not matches:
        raise RuntimeError(f"no library lib{target} in {directory}")
    return matches[0]
