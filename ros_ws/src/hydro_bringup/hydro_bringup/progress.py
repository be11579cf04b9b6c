"""
The one progress display of the commands that run for more than a few seconds.

`hydro sweep`, `hydro design`, `hydro sim` and `hydro launch` report through it: on a terminal,
one line on stderr redrawn in place (at most 5 times a second), what is being done, how far,
the time so far and, with a known total, the time left; where stderr is not a terminal (a pipe,
a log, CI), nothing, so that output meant for files stays clean. `HYDRO_PROGRESS=1` asks for a
plain line at every tenth of the way instead there (logs that should show it, and the tests
that wait on it); `HYDRO_PROGRESS=0` silences it on a terminal too.
"""
from __future__ import annotations

import os
import sys
import time

REDRAW = 0.2              # s between two redraws on a terminal


class Progress:
    """
    A progress display: call it with (done, total[, what]); `close` ends its line.

    `what` names the part of the work (a new one is reported at once); `total` None: not known.
    """

    def __init__(self, label: str, unit: str = "runs") -> None:
        self.label, self.unit = label, unit
        self.start = time.monotonic()
        self.drawn = 0.0               # monotonic time of the last redraw
        self.what, self.what_start = None, self.start     # the part of the work, its start
        self.written: tuple = ()       # (what, tenth) of the last line written
        self.open = False              # a terminal line is drawn and not yet ended
        wanted = os.environ.get("HYDRO_PROGRESS", "")
        self.terminal = sys.stderr.isatty() and wanted != "0"
        self.lines = not self.terminal and wanted == "1"

    def __call__(self, done: int, total: int | None = None, what: str = "") -> None:
        """Report `done` of `total` units (None: not known ahead) of the step `what`."""
        if not (self.terminal or self.lines):
            return
        now = time.monotonic()
        new = what != self.what
        if new:
            self.what, self.what_start = what, now
        elapsed = now - self.start
        head = f"{self.label}{': ' + what if what else ''}"
        count = f"{done}/{total}" if total else f"{done}"
        count += f" {self.unit}" if self.unit else ""
        if self.terminal:
            finished = bool(total) and done >= total
            if now - self.drawn < REDRAW and not (finished or new):
                return
            self.drawn = now
            bar = ""
            if total:
                filled = min(25, 25 * done // total)
                bar = f" [{'#' * filled}{'.' * (25 - filled)}]"
                left = (now - self.what_start) / done * (total - done) if done else None
                count += f", {elapsed:.0f} s" + (f", ~{left:.0f} s left" if left is not None
                                                 else "")
            else:
                count += f", {elapsed:.0f} s"
            print(f"\r\033[K{head}{bar} {count}", end="", file=sys.stderr, flush=True)
            self.open = True
            return
        tenth = 10 * done // total if total else done
        if (what, tenth) != self.written:
            self.written = (what, tenth)
            pct = f" ({100 * done // total} %)" if total else ""
            print(f"{head}: {count}{pct}, {elapsed:.0f} s", file=sys.stderr, flush=True)

    def close(self) -> None:
        """End the terminal line, so that what is printed next starts on its own."""
        if self.open:
            print(file=sys.stderr, flush=True)
            self.open = False
