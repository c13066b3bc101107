"""Commands that make a kit: `codegen` (arm file or URDF -> C, manifest, library) and `import`; and
`example`, which copies the control-loop example that builds against a kit."""

from __future__ import annotations

import sys
from pathlib import Path

from ..arm import armfile
from ..base import outdir
from .options import (
    FILE_OUT_HELP,
    OUT_HELP,
    add_arm_options,
    add_force,
    arm_help,
    arm_options,
    arm_path,
    out_file,
    warn,
)


def _codegen(args) -> int:
    from ..kit.codegen import codegen

    out = codegen(args.arm, args.out, args.real, warn=warn, force=args.force, **arm_options(args))
    print(f"hybridgen: wrote {out}/ (C sources, manifest.json, footprint.json, shared library)")
    return 0


def _import(args) -> int:
    from ..arm import urdf

    if not urdf.is_urdf(args.urdf):
        print(f"hybridgen: error: {args.urdf}: import reads a URDF (.urdf)", file=sys.stderr)
        return 2
    options = arm_options(args)
    text, warnings = urdf.to_arm_file(
        args.urdf, options["base"], options["tip"], options["task"], options["name"]
    )
    if args.out is not None:
        outdir.check_stamped(Path(args.out), outdir.IMPORT_STAMP, args.force)  # before any work or warning
    arm = armfile.parse(
        text.encode(),
        f"{args.urdf} [as arm file]",
        options["strict_inertia"],
        urdf.task_origin(args.urdf, options["task"]),
    )  # refuse before writing
    for line in (*warnings, *arm.warnings):
        warn(line)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    out = Path(args.out)
    outdir.check_stamped(out, outdir.IMPORT_STAMP, args.force)  # again: it may have changed while we worked
    outdir.write_file(out, text)
    print(f"hybridgen: wrote {out} (the arm file of {arm.name}; review it, then codegen it)")
    return 0


def _example(args) -> int:
    from ..base.resources import example_dir

    source = example_dir()
    out = Path(args.out)
    with outdir.replacing(out, "example", args.force) as staging:  # never over a user's files
        for path in sorted(source.iterdir()):
            if path.is_file():
                (staging / path.name).write_bytes(path.read_bytes())
    print(
        f"hybridgen: wrote {out}/ (the control_loop example); build it against a kit: "
        f"make -C {out} ARM_DIR=/absolute/path/to/kit (see {out}/README.md)"
    )
    return 0


def register(commands) -> None:
    """codegen, example and import."""
    cg = commands.add_parser("codegen", help="arm file -> C sources, manifest.json and shared library")
    cg.add_argument("arm", type=arm_path, help=arm_help())
    cg.add_argument(
        "--out",
        default=None,
        help=OUT_HELP + " [default: generated/<name>]",
    )
    cg.add_argument("--real", default="double", choices=["double", "float"], help="scalar type of the C code")
    add_arm_options(cg)
    add_force(cg)
    cg.set_defaults(run=_codegen)
    ex = commands.add_parser("example", help="copy the control_loop example (C, Makefile, CMake) into --out")
    ex.add_argument("--out", default="control_loop", help=OUT_HELP)
    add_force(ex)
    ex.set_defaults(run=_example)
    imp = commands.add_parser("import", help="URDF -> the equivalent arm file (--out FILE, or stdout)")
    imp.add_argument("urdf", help="the URDF file")
    imp.add_argument(
        "--out",
        default=None,
        type=out_file("arm.yaml"),
        help=FILE_OUT_HELP + ": the arm file; an existing one only if import wrote it and it was not "
        "edited since [default: standard output]",
    )
    add_force(imp)
    add_arm_options(imp)
    imp.set_defaults(run=_import)
