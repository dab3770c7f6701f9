"""Building a generated tree with CMake into the cache (:func:`amgen.resources.cache_dir`).

The CMake project is rendered from ``templates/cmake/runtime.cmake.j2`` into the build directory:
it adds ``c_runtime/``, the generated tree and, when asked, the C ABI over the C++/Eigen headers
(``templates/cpp/binding.cpp.j2``, over the manifest's state functions). A build directory is keyed
by a hash of everything that goes into it (the generated tree, the C runtime, the rendered project
and the options), so a rebuild happens only when something changed; a file lock keeps parallel
processes from building the same directory twice.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import shutil
import subprocess
from pathlib import Path

from amgen import resources
from amgen.codegen.manifest import STATE_FUNCTIONS
from amgen.errors import AmgenInputError

# C++/Eigen types of the manifest's output shapes (templates/cpp/robot.hpp.j2).
EIGEN_TYPES = {"m": "TaskVector", "mn": "TaskJacobian", "nn": "Matrix", "n": "Vector"}


def tree_digest(tree: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(p for p in tree.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(path.relative_to(tree).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def eigen_prefix() -> Path | None:
    """Eigen's CMake package from the ``cmeel-eigen`` wheel, if installed (else the system's)."""
    spec = importlib.util.find_spec("cmeel")
    if spec and spec.origin:
        prefix = Path(spec.origin).resolve().parent.parent / "cmeel.prefix"
        if (prefix / "share" / "eigen3").is_dir():
            return prefix
    return None


def _project(tree: Path, bindings: bool) -> dict[str, str]:
    """The rendered CMake project (and binding source) that builds ``tree``."""
    from amgen.codegen.templating import environment

    env = environment()
    files = {
        "CMakeLists.txt": env.get_template("cmake/runtime.cmake.j2").render(
            template="cmake/runtime.cmake.j2",
            tree=tree.as_posix(),
            c_runtime=resources.c_runtime().as_posix(),
            bindings=bindings,
        )
    }
    if bindings:
        files["eigen_binding.cpp"] = binding_source()
    return files


def binding_source() -> str:
    """The C ABI over a robot's C++/Eigen header (one source for every robot: -DAM_ROBOT=...)."""
    from amgen.codegen.templating import environment

    return (
        environment()
        .get_template("cpp/binding.cpp.j2")
        .render(template="cpp/binding.cpp.j2", functions=STATE_FUNCTIONS, types=EIGEN_TYPES)
    )


def build(
    tree: Path, precision: str = "double", compiler: str | None = None, bindings: bool = False
) -> Path:
    """Configure and build ``tree`` as shared libraries; return the build directory.

    ``bindings``: also the C ABI over the C++/Eigen headers (needs a C++ compiler and Eigen)."""
    tree = Path(tree).resolve()
    options = [
        "-DBUILD_SHARED_LIBS=ON",
        "-DCMAKE_BUILD_TYPE=Release",
        f"-DAMGEN_FLOAT={'ON' if precision == 'float' else 'OFF'}",
    ]
    if compiler:
        options.append(f"-DCMAKE_C_COMPILER={compiler}")
    prefix = eigen_prefix() if bindings else None
    if prefix:
        options.append(f"-DCMAKE_PREFIX_PATH={prefix}")
    project = _project(tree, bindings)
    digest = tree_digest(tree) + tree_digest(resources.c_runtime())
    digest += "".join(k + v for k, v in project.items()) + " ".join(options)
    key = hashlib.sha256(digest.encode()).hexdigest()[:16]
    directory = resources.cache_dir() / f"cmake-{precision}-{key}"
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        stamp = directory / ".built"
        if not stamp.exists():
            source = directory / "src"
            source.mkdir(exist_ok=True)
            for name, text in project.items():
                (source / name).write_text(text, encoding="utf-8")
            _run(["cmake", "-S", str(source), "-B", str(directory / "build"), *options])
            _run(["cmake", "--build", str(directory / "build"), "--parallel", "2"])
            stamp.touch()
    return directory / "build"


def _run(command):
    if shutil.which(command[0]) is None:
        raise AmgenInputError(
            f"{command[0]} is not installed (needed to build the generated C code)"
        )
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stdout}\n{result.stderr}")


def shared_library(directory: Path, target: str) -> Path:
    matches = sorted(directory.rglob(f"lib{target}.so")) + sorted(
        directory.rglob(f"lib{target}.dylib")
    )
    if not matches:
        raise RuntimeError(f"no library lib{target} in {directory}")
    return matches[0]
