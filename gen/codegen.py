"""The whole pipeline: arm file -> model -> kernels -> manifest and C -> library, written atomically."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from . import armfile, build, emit, kernels, model


def generate(arm: armfile.Arm, real: str = "double") -> dict[str, str]:
    """File name -> text of every generated file for ``arm``."""
    if real not in emit.NUMERICS:
        raise ValueError(f"real must be one of {sorted(emit.NUMERICS)}, got {real!r}")
    printed = kernels.build(model.build(arm), arm.task_indices, arm.name, real)
    return emit.render(emit.manifest(arm, printed, real), printed)


def codegen(arm_path: str | Path, out: str | Path | None = None, real: str = "double") -> Path:
    """Generate and compile into ``out`` (default ``generated/<name>``).

    Everything is written to a temporary folder beside ``out`` and moved into
    place only once the library compiled, so a failed or interrupted run leaves
    a previous ``out`` untouched.
    """
    arm = armfile.load(arm_path)
    files = generate(arm, real)
    out = Path(out) if out is not None else Path("generated") / arm.name
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        for name, text in files.items():
            (staging / name).write_text(text)
        build.compile_library(staging, arm.name)
        _replace(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out


def _replace(new: Path, out: Path) -> None:
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        out.rename(old)
    new.rename(out)
    if old is not None:
        shutil.rmtree(old)
