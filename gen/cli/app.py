"""The `hybridgen` command line. Exit status: 0 ok, 2 bad input (one line, no traceback)."""

from __future__ import annotations

import argparse
import sys

from ..analysis.stability import GainError
from ..arm.armfile import ArmFileError
from ..base.outdir import OutputError
from ..base.version import __version__
from ..kit.build import BuildError
from . import analyses, certify, checks, kit, tune
from .analyses import SafetyError
from .options import MissingDependency


class _Help(argparse.HelpFormatter):
    """Every option's default at the end of its help, where it has one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (
            action.default not in (None, argparse.SUPPRESS)
            and action.option_strings
            and "[default" not in text
        ):
            text += " [default: %(default)s]"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and the defaults in --help."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="hybridgen", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hybridgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for family in (kit, analyses, certify, checks, tune):
        family.register(commands)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ArmFileError, GainError, MissingDependency, OutputError, SafetyError) as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    except BuildError as exc:
        print(f"hybridgen: internal error, the generated C did not compile:\n{exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
