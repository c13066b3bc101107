"""Exact counts of floating-point operations and libm calls per call: the generated C compiled as
C++ with a counting real type (templates/counted.hpp)."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

from hybridgen.library.loader import read_manifest

from . import BenchError
from .harness import TEMPLATES, render

COUNTS = ("flops", "sqrt", "sin", "cos", "atan2", "hypot", "fabs")


def count_operations(folder: Path) -> dict[str, dict[str, float]]:
    """Floating-point operations and libm calls per call of each timed library function, on
    the harness's inputs: the generated C compiled as C++ with a counting real type."""
    spec = read_manifest(folder)
    name = spec["name"]
    header = (folder / f"{name}.h").read_text()
    typedef = f"typedef double {name}_real;"
    if header.count(typedef) != 1:
        raise BenchError(f"{name}.h: expected one '{typedef}' (a double-precision library)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # Both next to each other: the source includes its header from its own folder.
        (tmp / f"{name}.h").write_text(header.replace(typedef, f"typedef hybridgen_counted {name}_real;"))
        (tmp / f"{name}.c").write_text((folder / f"{name}.c").read_text())
        (tmp / "counted.hpp").write_text((TEMPLATES / "counted.hpp").read_text())
        (tmp / "count.cpp").write_text(render("count.cpp.jinja", spec))
        exe = tmp / "count"
        subprocess.run(
            [
                "g++",
                "-std=c++17",
                "-O1",
                f"-I{tmp}",
                "-include",
                "counted.hpp",
                "-x",
                "c++",
                str(tmp / f"{name}.c"),
                str(tmp / "count.cpp"),
                "-o",
                str(exe),
            ],
            check=True,
        )
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {
        fields[0]: dict(zip(COUNTS, map(float, fields[1:]))) for fields in map(str.split, out.splitlines())
    }
