"""The `hybridgen` command line. Exit status: 0 ok, 2 bad input (one line, no traceback)."""

from __future__ import annotations

import argparse
import difflib
import re
import sys

from ..analysis.stability import GainError
from ..arm.armfile import ArmFileError
from ..base.outdir import OutputError
from ..base.version import __version__
from ..kit.build import BuildError
from . import analyses, certify, checks, docs, kit, tune
from .analyses import PaperError, SafetyError
from .options import FILE_OUT_HELP, OUT_HELP, MissingDependency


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
    """argparse with one-line errors, the defaults in --help, and no abbreviated options:
    ``--sample`` is an error (with a suggestion), never silently ``--samples``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Help)
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        self._given = list(sys.argv[1:] if args is None else args)  # for error()'s suggestions
        return super().parse_known_args(args, namespace)

    def error(self, message):
        # A mistyped command or choice (--scenario, --real): the nearest one suggested.
        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if choice:
            known = [c.strip(" '\"") for c in choice.group(2).split(",")]
            message += _suggestion(choice.group(1), known)
        # A required option mistyped (--bse for --base): argparse reports the missing one
        # before the unknown one, so name the typo here, or it is never mentioned.
        missing = re.match(r"the following arguments are required: (.*)", message)
        if missing:
            unknown = [
                word.partition("=")[0]
                for word in getattr(self, "_given", [])
                if word.startswith("--") and word.partition("=")[0] not in self._option_string_actions
            ]
            for option in missing.group(1).split(", "):
                close = difflib.get_close_matches(option, unknown, n=1, cutoff=0.6)
                if close:
                    message += f" ({close[0]} is not an option: did you mean {option}?)"
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _suggestion(word: str, known) -> str:
    """ " (did you mean --samples?)" for the closest of ``known`` to ``word``, or ""."""
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _unknown_options(commands, name: str, unknown: list[str]) -> None:
    """Refuse the arguments the command ``name`` does not know: an option of other commands says
    which (``codegen --kp 3``: the gains are not generated in), any other suggests the nearest
    option of its own."""
    command = commands.choices[name]
    option = unknown[0].partition("=")[0]
    others = [n for n, c in commands.choices.items() if option in c._option_string_actions]
    if option.startswith("-") and others:
        hint = f" ({option} is an option of {', '.join(others)}, not of {name})"
    else:
        hint = _suggestion(option, command._option_string_actions) if option.startswith("-") else ""
    command.error(f"unrecognized arguments: {' '.join(unknown)}{hint}")


def _name_outputs(commands) -> None:
    """--out DIR where a command writes a folder (its help starts with OUT_HELP), --out FILE where
    it writes one file (FILE_OUT_HELP): the usage line says which, in every command."""
    for name, command in commands.choices.items():
        out = command._option_string_actions.get("--out")
        if out is None:
            continue
        kinds = {OUT_HELP: "DIR", FILE_OUT_HELP: "FILE"}
        kind = next((k for text, k in kinds.items() if (out.help or "").startswith(text)), None)
        if kind is None:  # a programming error, caught by any test that runs the command line
            raise AssertionError(f"{name} --out: its help must start with OUT_HELP or FILE_OUT_HELP")
        out.metavar = kind


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="hybridgen", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hybridgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for family in (kit, analyses, certify, checks, tune, docs):
        family.register(commands)
    _name_outputs(commands)
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        _unknown_options(commands, args.command, unknown)
    try:
        return args.run(args)
    except (ArmFileError, GainError, MissingDependency, OutputError, PaperError, SafetyError) as exc:
        print(f"hybridgen: error: {exc}", file=sys.stderr)
        return 2
    except BuildError as exc:
        print(f"hybridgen: internal error, the generated C did not compile:\n{exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
