"""``amgen firmware``: a self-contained Cortex-M source tree for one scenario, and its analysis.

:func:`firmware_files` collects, for a scenario on its robot and a target, everything the image
needs: the robot's generated model and controllers (``generated/``), the scenario's generated
reference and control step (:mod:`amgen.refcode`), the hand-written C runtime (``runtime/``), the
board support for QEMU's mps2 boards (``board/``: startup, linker script, semihosting,
instruction counter), ``main.c``, a CMake project, a toolchain file and a README. The same tree
built without the toolchain file is the host library of ``amgen simulate --backend c``.

:func:`analyse` reads a built image: flash/RAM of the whole image and of the controller's
objects (the linker map), the static stack of every public function (``-fstack-usage`` and the
call graph of ``-fcallgraph-info=su``) and the libraries linked.
"""

from __future__ import annotations

import fcntl
import hashlib
import re
import shlex
import shutil
import subprocess
from pathlib import Path

from amgen import resources
from amgen.codegen.emit import write_tree
from amgen.codegen.templating import environment
from amgen.control.refcode import scenario_files, scenario_id
from amgen.control.scenario import Scenario, load_scenario
from amgen.errors import AmgenInputError
from amgen.model.description import RobotDescription, load_description
from amgen.runtime import loader

TARGETS = {
    "cortex-m4f": dict(
        cpu_flags="-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard",
        real="float",
        machine="mps2-an386",
        mhz=168,
        cpu_doc="Cortex-M4 with the single-precision FPv4-SP FPU: the controller in float "
        "(-DAM_USE_FLOAT)",
    ),
    "cortex-m7": dict(
        cpu_flags="-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard",
        real="double",
        machine="mps2-an500",
        mhz=216,
        cpu_doc="Cortex-M7 with the double-precision FPv5-D16 FPU: the controller in double",
    ),
}
PIPE_IN, PIPE_OUT = "amgen-pil.in", "amgen-pil.out"
REPEAT = 64  # calls per instruction measurement of one function
HOLD_SECONDS = 0.5  # main.c holds the last safe command this long, then commands zero velocity
RUNTIME = (
    "am_common.h",
    "am_mathf.h",
    "am_linalg.h",
    "am_linalg.c",
    "am_lanes.h",  # the host build's simulate_lanes only
)
BOARD = ("startup.c", "mps2.ld", "am_semihost.h", "am_semihost.c", "am_measure.h", "am_measure.c")


def check_target(target: str) -> dict:
    if target not in TARGETS:
        raise AmgenInputError(
            f"--target: unknown target {target!r} (allowed: {', '.join(TARGETS)})"
        )
    return TARGETS[target]


def image_name(scenario: Scenario, target: str) -> str:
    return f"{scenario_id(scenario)}_{target.replace('-', '_')}"


def firmware_files(scenario: Scenario, desc: RobotDescription, target: str) -> dict[str, str]:
    """``{relative path: text}`` of the firmware tree."""
    spec = check_target(target)
    tree = loader.generated_tree(desc)
    files = {}
    for name in (
        f"am_{desc.name}.h",
        f"am_{desc.name}.c",
        f"am_{desc.name}_control.h",
        f"am_{desc.name}_control.c",
        f"am_{desc.name}_lanes.h",
    ):
        files[f"generated/{name}"] = (tree / "c" / name).read_text(encoding="utf-8")
    for rel, text in scenario_files(scenario, desc).items():
        if rel.startswith("c/"):
            files["generated/" + rel[2:]] = text
    for name in RUNTIME:
        files[f"runtime/{name}"] = (resources.c_runtime() / name).read_text(encoding="utf-8")
    for name in BOARD:
        path = resources.c_runtime() / "firmware" / name
        files[f"board/{name}"] = path.read_text(encoding="utf-8")
    sid = scenario_id(scenario)
    n_params = sum(desc.n if p.is_vector else 1 for p in desc.parameters)
    context = dict(
        scenario=scenario.name,
        robot=desc.name,
        target=target,
        name=image_name(scenario, target),
        prefix=f"am_{sid}",
        PREFIX=f"AM_{sid.upper()}",
        rp=f"am_{desc.name}",
        RP=f"AM_{desc.name.upper()}",
        n=desc.n,
        n_params=n_params,
        T0=scenario.T0,
        real=spec["real"],
        cpu_flags=spec["cpu_flags"],
        cpu_doc=spec["cpu_doc"],
        machine=spec["machine"],
        pipe_in=PIPE_IN,
        pipe_out=PIPE_OUT,
        repeat=REPEAT,
        hold_seconds=HOLD_SECONDS,
        hold_limit=max(1, round(HOLD_SECONDS / scenario.T0)),
        source=scenario.path.name,
        robot_source=desc.path.name,
        files=sorted(files),
    )
    env = environment()
    for template, target_name in (
        ("firmware/main.c.j2", "main.c"),
        ("firmware/CMakeLists.txt.j2", "CMakeLists.txt"),
        ("firmware/toolchain.cmake.j2", "toolchain.cmake"),
        ("firmware/README.md.j2", "README.md"),
    ):
        files[target_name] = env.get_template(template).render(template=template, **context)
    return dict(sorted(files.items()))


def write_firmware(scenario: Scenario, desc: RobotDescription, target: str, out: Path) -> Path:
    write_tree(firmware_files(scenario, desc, target), Path(out))
    return Path(out)


def _run(command, cwd=None):
    if shutil.which(command[0]) is None:
        raise AmgenInputError(
            f"{command[0]} is not installed (needed for the firmware: apt-get install "
            "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm cmake)"
        )
    result = subprocess.run(command, capture_output=True, text=True, cwd=cwd)
    if result.returncode != 0:
        raise RuntimeError(
            f"{' '.join(map(str, command))} failed:\n{result.stdout}\n{result.stderr}"
        )
    return result.stdout


def build_firmware(tree: Path) -> Path:
    """The user's commands: cmake with the tree's toolchain file; returns the .elf."""
    tree = Path(tree).resolve()
    if shutil.which("arm-none-eabi-gcc") is None:
        raise AmgenInputError(
            "arm-none-eabi-gcc is not installed (apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi)"
        )
    _run(
        [
            "cmake",
            "-S",
            str(tree),
            "-B",
            str(tree / "build"),
            f"-DCMAKE_TOOLCHAIN_FILE={tree / 'toolchain.cmake'}",
        ]
    )
    _run(["cmake", "--build", str(tree / "build")])
    elves = sorted((tree / "build").glob("*.elf"))
    if not elves:
        raise RuntimeError(f"no .elf in {tree / 'build'}")
    return elves[0]


def host_library(scenario: Scenario, desc: RobotDescription, precision: str) -> Path:
    """The scenario's tree built for the host (shared library), cached by content and precision."""
    files = firmware_files(scenario, desc, "cortex-m7")
    digest = hashlib.sha256(
        "".join(k + v for k, v in files.items()).encode() + precision.encode()
    ).hexdigest()[:16]
    directory = resources.cache_dir() / "loops" / f"{scenario_id(scenario)}-{precision}-{digest}"
    directory.parent.mkdir(parents=True, exist_ok=True)
    lock_path = directory.parent / f".{directory.name}.lock"
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        stamp = directory / ".built"
        if not stamp.exists():
            if directory.exists():
                shutil.rmtree(directory)
            write_tree(files, directory / "src")
            _run(
                [
                    "cmake",
                    "-S",
                    str(directory / "src"),
                    "-B",
                    str(directory / "build"),
                    "-DCMAKE_BUILD_TYPE=",
                    f"-DAMGEN_FLOAT={'ON' if precision == 'float' else 'OFF'}",
                ]
            )
            _run(["cmake", "--build", str(directory / "build")])
            stamp.touch()
    matches = sorted((directory / "build").glob(f"libam_{scenario_id(scenario)}_loop.*"))
    if not matches:
        raise RuntimeError(f"no host library in {directory / 'build'}")
    return matches[0]


# --------------------------------------------------------------------------------------------
# Analysis of a built image


CONTROLLER_OBJECTS = ("model", "control", "reference", "loop", "am_linalg")


def _object_kind(path: str, desc_name: str, sid: str) -> str | None:
    name = path.rsplit("(", 1)[-1].rstrip(")") if "(" in path else Path(path).name
    base = name.split(".c.obj")[0].split(".c.o")[0]
    table = {
        f"am_{desc_name}": "model",
        f"am_{desc_name}_control": "control",
        f"am_{sid}_reference": "reference",
        f"am_{sid}_loop": "loop",
        "am_linalg": "runtime",
    }
    if base in table:
        return table[base]
    if "libm.a" in path:
        return "libm"
    if "libc" in path:
        return "libc"
    if "libgcc" in path:
        return "libgcc"
    return "board"


def map_sizes(map_file: Path, desc_name: str, sid: str) -> dict:
    """Bytes per object group and region (flash: .text, .rodata, .data init; RAM: .data, .bss)."""
    text = map_file.read_text(encoding="utf-8", errors="replace")
    start = text.find("Linker script and memory map")
    body = text[start:] if start >= 0 else text
    sizes: dict = {}
    pattern = re.compile(
        r"^ (\.[A-Za-z_.$0-9]+|COMMON)(?:\s*\n)?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S.*)$", re.M
    )
    for match in pattern.finditer(body):
        section, size, where = match.group(1), int(match.group(3), 16), match.group(4)
        if size == 0 or not section.startswith(
            (".text", ".rodata", ".data", ".bss", "COMMON", ".ARM.exidx")
        ):
            continue
        kind = _object_kind(where.strip(), desc_name, sid)
        if kind is None:
            continue
        region = (
            "ram"
            if section.startswith((".bss", "COMMON"))
            else "flash+ram"
            if section.startswith(".data")
            else "flash"
        )
        entry = sizes.setdefault(kind, {"flash": 0, "ram": 0})
        if region in ("flash", "flash+ram"):
            entry["flash"] += size
        if region in ("ram", "flash+ram"):
            entry["ram"] += size
    return sizes


def image_sizes(elf: Path) -> dict:
    out = _run(["arm-none-eabi-size", "-A", str(elf)])
    sections = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0].startswith("."):
            sections[parts[0]] = int(parts[1])
    flash = sum(
        v for k, v in sections.items() if k in (".isr_vector", ".text", ".ARM.exidx", ".data")
    )
    ram = sum(v for k, v in sections.items() if k in (".data", ".bss"))
    return {
        "sections": sections,
        "flash": flash,
        "ram_static": ram,
        "stack_reserved": sections.get(".stack", 0),
    }


def object_sizes(build_dir: Path) -> dict:
    """arm-none-eabi-size (text, data, bss) of each controller object, every function included
    (what a user linking without --gc-sections would get)."""
    objects = sorted(p for p in build_dir.rglob("*.obj") if "amgen_controller" in str(p))
    result = {}
    for obj in objects:
        lines = _run(["arm-none-eabi-size", str(obj)]).splitlines()
        text, data, bss = (int(v) for v in lines[-1].split()[:3])
        result[obj.name.replace(".c.obj", "")] = {"text": text, "data": data, "bss": bss}
    return result


def _callgraph(build_dir: Path) -> tuple[dict, dict]:
    """Static frame sizes and call edges from every ``.ci`` file (GCC's -fcallgraph-info=su)."""
    frames, edges = {}, {}
    node = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?\\n[^"]*?\\n(\d+) bytes \((\w+)\)')
    edge = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
    for ci in sorted(build_dir.rglob("*.ci")):
        text = ci.read_text(encoding="utf-8", errors="replace")
        for m in node.finditer(text):
            frames[m.group(1)] = (int(m.group(2)), m.group(3))
        for m in edge.finditer(text):
            edges.setdefault(m.group(1), set()).add(m.group(2))
    return frames, edges


def static_stack(build_dir: Path, functions) -> dict:
    """Worst-case stack of each function: its frame plus the deepest callee chain (static frames
    of GCC's .su/.ci; callees without a frame record, i.e. libm, are listed and counted as 0)."""
    frames, edges = _callgraph(build_dir)
    memo: dict = {}
    external: set = set()

    def depth(f, seen=()):
        if f in memo:
            return memo[f]
        if f not in frames:
            external.add(f)
            return 0
        if f in seen:
            return 0
        own = frames[f][0]
        below = max((depth(c, seen + (f,)) for c in edges.get(f, ())), default=0)
        memo[f] = own + below
        return memo[f]

    result = {f: depth(f) for f in functions if f in frames}
    return {
        "bytes": result,
        "unbounded_or_dynamic": sorted(f for f, (_, q) in frames.items() if q != "static"),
        "callees_without_frame_info": sorted(external),
    }


def library_references(map_file: Path) -> dict:
    """Library symbols the linker pulled in, by the kind of object that referenced them (the map's
    "Archive member included to satisfy reference by file (symbol)" list)."""
    text = map_file.read_text(encoding="utf-8", errors="replace")
    head = (
        text[: text.find("Discarded input sections")]
        if "Discarded input sections" in text
        else text
    )
    refs: dict = {}
    for m in re.finditer(r"^\S+\.a\(([^)]+)\)\n\s+(\S+) \(([^)]+)\)$", head, re.M):
        referrer, symbol = m.group(2), m.group(3)
        kind = (
            "controller"
            if "libamgen_controller.a" in referrer
            else "library"
            if ".a(" in referrer
            else "board"
        )
        refs.setdefault(kind, set()).add(symbol)
    return {k: sorted(v) for k, v in refs.items()}


def analyse(tree: Path, scenario: Scenario, desc: RobotDescription, target: str) -> dict:
    tree = Path(tree)
    build_dir = tree / "build"
    elf = next(iter(sorted(build_dir.glob("*.elf"))))
    sid, rp = scenario_id(scenario), f"am_{desc.name}"
    sizes = map_sizes(build_dir / f"{image_name(scenario, target)}.map", desc.name, sid)
    controller = {
        k: sizes.get(k, {"flash": 0, "ram": 0})
        for k in ("model", "control", "reference", "loop", "runtime")
    }
    total_flash = sum(v["flash"] for v in controller.values())
    names = [
        f"{rp}_{f}"
        for f in (
            "fused_terms",
            "kinematic_control",
            "dynamic_compensation",
            "saturate",
            "task_pose",
            "task_jacobian",
            "prepare",
            "plant_step",
        )
    ]
    names += [f"am_{sid}_reference", f"am_{sid}_control_step", f"am_{sid}_world_step"]
    names += sorted(f for f in _callgraph(build_dir)[0] if f.startswith("am_") and f not in names)
    symbols = _run(["arm-none-eabi-nm", str(elf)])
    soft_double = sorted({line.split()[-1] for line in symbols.splitlines() if "__aeabi_d" in line})
    return {
        "size_bytes": {
            "model_controller_reference_flash": total_flash,
            "model_controller_reference_ram": sum(v["ram"] for v in controller.values()),
            "by_part": controller,
            "libraries": {k: sizes[k] for k in ("libm", "libc", "libgcc", "board") if k in sizes},
            "image": image_sizes(elf),
            "objects_unlinked": object_sizes(build_dir),
            "method": "linker map (-Wl,-Map, --gc-sections: only what is linked) summed per "
            "object; image: arm-none-eabi-size -A (flash = .isr_vector + .text + .ARM.exidx "
            "+ .data)",
        },
        "stack_static": static_stack(build_dir, names),
        "soft_double_routines": soft_double,
        "library_symbols_referenced": library_references(
            build_dir / f"{image_name(scenario, target)}.map"
        ),
    }


def load_case(spec: str, robot: str | None) -> tuple[Scenario, RobotDescription]:
    """A scenario (bundled name or file) on its own robot, or on ``robot`` of the same size."""
    desc = load_description(robot) if robot else None
    scenario = load_scenario(spec, desc.n if desc else None)
    return scenario, desc or load_description(scenario.robot)


def firmware_command(spec: str, robot: str | None, target: str, out: Path) -> str:
    """``amgen firmware``: write the tree (atomically: nothing on bad input); a summary line."""
    check_target(target)
    scenario, desc = load_case(spec, robot)
    files = firmware_files(scenario, desc, target)
    write_tree(files, Path(out))
    # CMake resolves a relative toolchain path against the build and source directories
    toolchain = shlex.quote(str(Path(out).resolve() / "toolchain.cmake"))
    out = shlex.quote(str(out))
    return (
        f"wrote {len(files)} files to {out}; build: cmake -S {out} -B {out}/build "
        f"-DCMAKE_TOOLCHAIN_FILE={toolchain} && cmake --build {out}/build"
    )
