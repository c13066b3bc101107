"""The `hybridgen` entry point: the rest of the command line is imported inside its Ctrl-C
guard, so an interrupt at any moment, imports included, ends with one line and exit status 130
(143 for SIGTERM, which ends a command the same way: hybridgen.base.signals)."""

import sys

from ..base.signals import exit_status, terminate_as_interrupt


def main(argv: list[str] | None = None) -> int:
    try:
        with terminate_as_interrupt():
            from .app import main as run

            return run(argv)
    except KeyboardInterrupt as exc:
        print(
            "hybridgen: interrupted; an output is replaced only once complete, so none was half-written",
            file=sys.stderr,
        )
        return exit_status(exc)
