"""A progress line with its rate and ETA, for the commands that take minutes.

On a terminal the line is redrawn in place; elsewhere (a log file, systemd's journal) it is
printed at every tenth of the work, so a log holds ten lines, not thousands. ``quiet`` prints
nothing. The ETA is the remaining work at the mean rate so far.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressMeter", "duration"]


def duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``1 h 02 min``."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class ProgressMeter:
    """``done / total (unit)``, the rate and the ETA, and whatever ``detail`` adds."""

    def __init__(
        self,
        total: int,
        what: str,
        unit: str = "trials",
        quiet: bool = False,
        stream: TextIO | None = None,
    ) -> None:
        self.total, self.what, self.unit, self.quiet = max(total, 1), what, unit, quiet
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.started = time.monotonic()
        self._printed_tenth = -1
        self._last = ""

    def line(self, done: int, detail: str = "") -> str:
        elapsed = time.monotonic() - self.started
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = "?" if rate == 0 else duration((self.total - done) / rate)
        shown_rate = f"{rate:.2f}" if rate < 10 else f"{rate:.0f}"
        text = (
            f"{self.what}: {done}/{self.total} {self.unit}  {shown_rate} {self.unit}/s  "
            f"ETA {eta if done < self.total else '0 s'}"
        )
        return f"{text}  {detail}" if detail else text

    def update(self, done: int, detail: str = "") -> None:
        if self.quiet:
            return
        line = self.line(done, detail)
        if line == self._last:
            return
        self._last = line
        if self.tty:
            self.stream.write("\r" + line.ljust(78))
            self.stream.flush()
            return
        tenth = (10 * done) // self.total
        if tenth > self._printed_tenth:
            self._printed_tenth = tenth
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty and not self.quiet and self._last:
            self.stream.write("\n")
            self.stream.flush()
