"""The whole pipeline: arm file -> model -> kernels -> manifest and C -> library, written atomically."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from ..arm import armfile, urdf
from ..base import outdir
from ..symbolic import kernels, model
from . import build, contract, emit, footprint


def generate(arm: armfile.Arm, real: str = "double", object_file: Path | None = None) -> dict[str, str]:
    """File name -> text of every generated file for ``arm``.

    The sources and manifest.json are the same on every machine. footprint.json is the host
    compiler's measure of them (stack and code size, with the library's own flags), so it is
    kept out of them; the manifest lists it among the files a later run replaces. The measure
    compiles the library's object; ``object_file``: where to keep it (codegen links it).
    """
    if real not in contract.NUMERICS:
        raise ValueError(f"real must be one of {sorted(contract.NUMERICS)}, got {real!r}")
    printed = kernels.build(model.build(arm), arm.name, real)
    spec = emit.manifest(arm, printed, real)
    files = emit.render(spec, printed, reports=(footprint.REPORT,))
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        measured = footprint.report(Path(tmp), spec, object_file)
    files[footprint.REPORT] = json.dumps(measured, indent=2, sort_keys=True) + "\n"
    return files


def load_arm(
    arm_path: str | Path,
    strict_inertia: bool = False,
    base: str | None = None,
    tip: str | None = None,
    task: tuple[str, ...] | None = None,
    name: str | None = None,
) -> armfile.Arm:
    """An arm file, or a URDF (``.urdf``: the chain ``base`` -> ``tip``, see :mod:`hybridgen.arm.urdf`)."""
    if urdf.is_urdf(arm_path):
        return urdf.load(arm_path, base, tip, task, name, strict_inertia)
    for option, value in (("--base", base), ("--tip", tip), ("--task", task), ("--name", name)):
        if value:
            raise armfile.ArmFileError(
                str(arm_path), option, "applies to a URDF (.urdf) only; an arm file " "gives it inside"
            )
    urdf.refuse_model(Path(arm_path))  # an MJCF named .mjcf would fail as YAML, far from the cause
    return armfile.load(arm_path, strict_inertia)


def codegen(
    arm_path: str | Path,
    out: str | Path | None = None,
    real: str = "double",
    warn=None,
    force: bool = False,
    **options,
) -> Path:
    """Generate and compile into ``out`` (default ``generated/<name>``).

    ``options`` go to :func:`load_arm` (``strict_inertia``, and ``base``, ``tip``, ``task``,
    ``name`` for a URDF); ``warn`` receives each warning line (default: none printed).
    ``out`` must be new, empty or an earlier codegen output (:mod:`hybridgen.base.outdir`): it is
    checked before the work starts, and the new folder replaces it only once the library
    compiled, so a refused, failed or interrupted run leaves it as it was. A source of an
    earlier output edited by hand is refused (its sha256 is in the manifest) unless ``force``.
    """
    arm = load_arm(arm_path, **options)
    out = Path(out) if out is not None else build.default_folder(arm.name)
    outdir.check(out, "library", force)  # a refused OUT is the one line said, before any warning
    for line in arm.warnings if warn else ():
        warn(line)
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / f"{arm.name}.o"
        files = generate(arm, real, obj)  # one compile: the footprint's object is the library's
        with outdir.replacing(out, "library", force) as staging:
            for name, text in files.items():
                (staging / name).write_bytes(text.encode())  # the bytes the manifest's sha256 are of
            build.link_library(obj, staging, arm.name)
    return out
