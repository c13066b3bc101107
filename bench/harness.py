"""The C++ harness: the arms it runs, codegen and compile times, and ns per call of the generated
functions beside LAPACK, Eigen and Pinocchio."""

from __future__ import annotations

import platform
import subprocess
import tempfile
import time
from importlib.resources import files
from pathlib import Path

from hybridgen.arm import armfile
from hybridgen.kit import build, codegen, footprint
from hybridgen.kit.emit import environment
from hybridgen.library.loader import read_manifest
from hybridgen.symbolic import kernels, model

from . import BenchError
from .pinocchio import EIGEN_INCLUDE, PINOCCHIO_DEFINES, pinocchio_chain

# The harness templates ship inside this package (bench/templates/), found through it, never
# through the current folder.
TEMPLATES = Path(str(files("hybridgen.bench"))) / "templates"


SYNTHETIC_JOINTS = (2, 4, 6, 8, 10, 12)


HARNESS = {"repeats": 11, "calls": 10_000, "batch": 100, "sets": 64}


def synthetic_arm(n: int) -> str:
    """A standard-DH chain of n revolute joints with alternating +-90 deg twists."""
    joints = "".join(
        f"  - {{type: revolute, a: 0.3, alpha: {'pi/2' if i % 2 == 0 else '-pi/2'}, d: 0.1, theta: 0, "
        "limits: [-pi, pi], mass: 1.0, com: [-0.15, 0, 0], inertia: [0.01, 0.02, 0.02, 0, 0, 0]}\n"
        for i in range(n)
    )
    return (
        f"name: synthetic_{n}\nconvention: standard\ngravity: [0, 0, -9.81]\n"
        f"task: [x, y, z, rx, ry, rz]\njoints:\n{joints}"
    )


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def generate_timed(arm_path: Path, out: Path) -> dict:
    """Codegen (symbolic model, kernels, rendering) and compile times, measured separately."""
    arm = armfile.load(arm_path)
    start = time.perf_counter()
    printed = kernels.build(model.build(arm), arm.name, "double")
    symbolic = time.perf_counter() - start
    start = time.perf_counter()
    folder = codegen.codegen(arm_path, out)
    whole = time.perf_counter() - start
    start = time.perf_counter()
    build.compile_library(folder, arm.name)
    compile_s = time.perf_counter() - start
    return {
        "arm": arm.name,
        "nq": arm.nq,
        "symbolic_s": symbolic,
        "codegen_and_compile_s": whole,
        "compile_s": compile_s,
        "source_lines": (folder / f"{arm.name}.c").read_text().count("\n"),
        "code_bytes": footprint.read_report(folder)["code_bytes"],
        "instructions": sum(k.n_operations for k in printed),
        "folder": str(folder),
    }


def render(template: str, spec: dict, **extra) -> str:
    name = spec["name"]
    return (
        environment(TEMPLATES)
        .get_template(template)
        .render(m=spec, P=name, U=name.upper(), **HARNESS, **extra)
    )


def run_harness(
    folder: Path, arm: armfile.Arm, pinocchio: Path, progress=print
) -> dict[str, tuple[float, float]]:
    """Compile and run the C++ harness, one progress line per case; name -> (median, p99) ns
    per call, plus scalar_peak_flops_per_ns and the Pinocchio agreement checks as
    check_* -> (worst error, tolerance)."""
    spec = read_manifest(folder)
    with tempfile.TemporaryDirectory() as tmp:
        cpp, exe = Path(tmp) / "harness.cpp", Path(tmp) / "harness"
        cpp.write_text(render("harness.cpp.jinja", spec, pin=pinocchio_chain(arm)))
        compile_harness(
            folder,
            spec["name"],
            cpp,
            exe,
            [*PINOCCHIO_DEFINES, f"-I{pinocchio / 'include'}", f"-I{EIGEN_INCLUDE}"],
            [f"-L{pinocchio / 'lib'}", "-lpinocchio_default", f"-Wl,-rpath,{pinocchio / 'lib'}", "-llapack"],
        )
        return run_cases([str(exe)], spec["name"], "benchmark harness", progress)


def compile_harness(
    folder: Path, name: str, cpp: Path, exe: Path, flags=(), libraries=(), library_flags=()
) -> None:
    """The arm's C (the library's flags, plus ``library_flags``) and a C++ harness ``cpp`` linked
    into ``exe``; ``flags`` for the harness, ``libraries`` to link beside libm."""
    lib = exe.with_suffix(".o")
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            *build.CODEGEN_FLAGS,
            *library_flags,
            "-c",
            str(folder / f"{name}.c"),
            "-o",
            str(lib),
        ],
        check=True,
    )
    subprocess.run(
        ["g++", "-std=c++17", "-O2", "-DNDEBUG", *flags, f"-I{folder}", str(cpp), str(lib), *libraries, "-lm"]
        + ["-o", str(exe)],
        check=True,
    )


def run_cases(command: list[str], name: str, what: str, progress=print) -> dict[str, tuple[float, float]]:
    """Run a harness that prints 'case first second' per line: case -> (first, second), one
    progress line each; BenchError with its stderr if it fails."""
    results = {}
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as run:
        for line in run.stdout:
            case, first, second = line.split()
            results[case] = (float(first), float(second))
            progress(f"[bench] {name}: {case} {first} ({second})")
        error = run.stderr.read()
    if run.returncode != 0:
        raise BenchError(f"{name}: {what} failed ({run.returncode}): {error.strip()}")
    return results
