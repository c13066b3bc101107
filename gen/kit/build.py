"""Stage 5: generated sources -> a shared library, compiled warning-free under strict flags."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

from ..base import signals

STRICT_FLAGS = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wshadow",
    "-Wdouble-promotion",
    "-Wconversion",
    "-Werror",
]
# -funroll-loops: the linear algebra runs short loops of run-time length (the number of
# selected rows, the active window of the QR iteration), which unrolling speeds up; -O3 was
# slower than -O2 on the big straight-line kernels (docs/benchmarks.md).
# GCC may turn zeroing loops into memset calls (any C environment must provide memset,
# but the library is meant to need libm alone): keep the loops as written.
CODEGEN_FLAGS = ["-O2", "-funroll-loops", "-fno-tree-loop-distribute-patterns"]


class BuildError(RuntimeError):
    """The C compiler rejected generated code (a generator bug: please report it)."""


def compiler() -> str:
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler {cc!r} not found (set CC or install gcc)")
    return cc


def library_file(name: str) -> str:
    return f"lib{name}.so"


def default_folder(name: str) -> Path:
    """Where codegen writes the kit of the arm ``name`` without --out (relative to the working folder)."""
    return Path("generated") / name


def library_path(folder: Path, name: str) -> Path:
    return Path(folder) / library_file(name)


def library_flags() -> list[str]:
    """The flags every compile of the library uses (the footprint's measure too)."""
    return [*STRICT_FLAGS, *CODEGEN_FLAGS, "-fPIC"]


def compile_library(folder: Path, name: str) -> Path:
    """Compile ``folder/<name>.c`` into ``folder/lib<name>.so``."""
    folder = Path(folder)
    target = library_path(folder, name)
    command = [compiler(), *library_flags(), "-shared", "-o", str(target), str(folder / f"{name}.c"), "-lm"]
    _run(command)
    return target


def link_library(obj: Path, folder: Path, name: str) -> Path:
    """Link an object compiled with :func:`library_flags` (codegen's footprint measure, see
    :func:`hybridgen.footprint.report`) into ``folder/lib<name>.so``: the same library as
    :func:`compile_library` makes, without compiling the source a second time."""
    target = library_path(folder, name)
    _run([compiler(), "-shared", "-o", str(target), str(obj), "-lm"])
    return target


def _run(command: list[str]) -> None:
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode in (-signal.SIGINT, -signal.SIGTERM):  # the signal reached the compiler
        raise signals.raised_for(-result.returncode)  # too: an interrupt, not a build failure
    if result.returncode != 0:
        raise BuildError(f"{' '.join(command)}\n{result.stderr}")
