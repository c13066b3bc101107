"""Progress of a long command: a bar redrawn in place on a terminal; in a log or a pipe, where a
carriage return would pile every redraw onto one line, a plain line at each quarter."""

from __future__ import annotations

import sys
from typing import Callable, TextIO

QUARTERS = 4  # plain lines at 0, 25, 50, 75 and 100 %
WIDTH = 30


def bar(stream: TextIO | None = None) -> Callable[..., None]:
    """A function ``show(name, fraction, detail="", last=False)`` that reports ``fraction`` (0 to 1)
    of the work called ``name``; each name ends its line when it reaches 1, or at its ``last``
    report (work stopped short of 1: a log gets that line too)."""
    shown: dict[str, int] = {}  # name -> the last quarter printed (logs)
    printed: dict[str, str] = {}  # name -> the text last written
    ended: set[str] = set()  # names whose bar's line has ended (terminal)

    def show(name: str, fraction: float, detail: str = "", last: bool = False) -> None:
        out = stream or sys.stderr  # looked up per call: the caller may redirect stderr
        on_terminal = hasattr(out, "isatty") and out.isatty()
        fraction = min(max(fraction, 0.0), 1.0)
        text = f"{name:28s} {100 * fraction:5.1f} %" + (f", {detail}" if detail else "")
        ends = fraction >= 1.0 or last
        if printed.get(name) == text:  # a closing report that says what the last one said
            if on_terminal and ends and name not in ended:
                out.write("\n")  # but the bar's line still ends
                ended.add(name)
                out.flush()
            return
        printed[name] = text
        if on_terminal:
            filled = int(round(WIDTH * fraction))
            out.write(f"\r{name:28s} [{'#' * filled}{' ' * (WIDTH - filled)}] {text[29:]}")
            if ends:
                out.write("\n")
                ended.add(name)
        else:
            quarter = int(fraction * QUARTERS)
            if quarter <= shown.get(name, -1) and not last:
                return
            shown[name] = quarter
            out.write(text + "\n")
        out.flush()

    return show
