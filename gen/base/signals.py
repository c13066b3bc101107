"""Ctrl-C (SIGINT) and a process manager's stop (SIGTERM: ``kill``, systemd, a CI job's timeout)
end a command the same way: Python raises an exception where the signal lands, so every path that
cleans up after Ctrl-C (the staging folders of :mod:`hybridgen.base.outdir`, the certify journal,
a compiler child) cleans up after SIGTERM too. Without a handler, SIGTERM ends the process at
once and left a ``.OUT.*.tmp`` staging folder behind."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for a command ended by Ctrl-C
TERMINATED = 143  # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as Ctrl-C's KeyboardInterrupt is (a subclass, so it is handled alike)."""


def _raise_terminated(number, frame):
    raise Terminated


def exit_status(exc: KeyboardInterrupt) -> int:
    return TERMINATED if isinstance(exc, Terminated) else INTERRUPTED


def raised_for(number: int) -> KeyboardInterrupt:
    """The exception of a signal number (SIGINT or SIGTERM), e.g. one that ended a child."""
    return Terminated() if number == signal.SIGTERM else KeyboardInterrupt()


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` inside the block (main thread only: signals are not
    another thread's), the previous handler back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
