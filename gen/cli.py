"""The `hybridgen` command line. Exit status: 0 ok, 2 bad input (message, no traceback)."""
from __future__ import annotations

import argparse
import sys

from . import __version__
from .armfile import ArmFileError
from .build import BuildError
from .codegen import codegen


def _codegen(args) -> int:
    out = codegen(args.arm, args.out, args.real)
    print(f"hybridgen: wrote {out}/ (C sources, manifest.json, shared library)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hybridgen", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hybridgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    gen = commands.add_parser("codegen", help="arm file -> C sources, manifest.json and shared library")
    gen.add_argument("arm", help="arm file (YAML; see README)")
    gen.add_argument("--out", default=None, help="output folder (default: generated/<name>)")
    gen.add_argument("--real", default="double", choices=["double", "float"], help="scalar type of the C code")
    gen.set_defaults(run=_codegen)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ArmFileError as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    except BuildError as exc:
        print(f"hybridgen: internal error, the generated C did not compile:\n{exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
