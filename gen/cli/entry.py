"""The `hybridgen` entry point: the rest of the command line is imported inside its Ctrl-C
guard, so an interrupt at any moment, imports included, ends with one line and exit status 130."""

import sys

INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for a command ended by Ctrl-C


def main(argv: list[str] | None = None) -> int:
    try:
        from .app import main as run

        return run(argv)
    except KeyboardInterrupt:
        print(
            "hybridgen: interrupted; an output is replaced only once complete, so none was half-written",
            file=sys.stderr,
        )
        return INTERRUPTED
