"""The whole pipeline: arm file -> model -> kernels -> manifest and C -> library, written atomically."""
from __future__ import annotations

import tempfile
from pathlib import Path

from . import armfile, build, emit, footprint, kernels, model, outdir


def generate(arm: armfile.Arm, real: str = "double") -> dict[str, str]:
    """File name -> text of every generated file for ``arm``.

    The sources are compiled once here to measure their stack and code size (recorded in
    the manifest and the header), with the host compiler and the library's own flags.
    """
    if real not in emit.NUMERICS:
        raise ValueError(f"real must be one of {sorted(emit.NUMERICS)}, got {real!r}")
    printed = kernels.build(model.build(arm), arm.task_indices, arm.name, real)
    spec = emit.manifest(arm, printed, real)
    files = emit.render(spec, printed)
    cc = build.compiler()
    flags = [*build.STRICT_FLAGS, *build.CODEGEN_FLAGS]
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        measured = footprint.measure([cc, *flags], Path(tmp) / f"{arm.name}.c",
                                     [f"{arm.name}_{f['name']}" for f in spec["functions"]])
    spec["footprint"] = {"compiler": footprint.compiler_id(cc), "flags": " ".join(flags), **measured}
    return emit.render(spec, printed)


def codegen(arm_path: str | Path, out: str | Path | None = None, real: str = "double") -> Path:
    """Generate and compile into ``out`` (default ``generated/<name>``).

    ``out`` must be new, empty or an earlier codegen output (:mod:`hybridgen.outdir`): it is
    checked before the work starts, and the new folder replaces it only once the library
    compiled, so a refused, failed or interrupted run leaves it as it was.
    """
    arm = armfile.load(arm_path)
    out = Path(out) if out is not None else Path("generated") / arm.name
    outdir.check(out, "library")
    files = generate(arm, real)
    with outdir.replacing(out, "library") as staging:
        for name, text in files.items():
            (staging / name).write_text(text)
        build.compile_library(staging, arm.name)
    return out
