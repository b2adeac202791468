"""The progress bar of a sweep: one line on stderr, only on a terminal."""

from __future__ import annotations

import math
import sys
import time

#: Seconds between two redraws of the bar.
REDRAW_S = 0.2
#: Width of the bar in characters, and of the line cleared at the end.
BAR_WIDTH = 30
LINE_WIDTH = 90


class Progress:
    """A one-line progress bar over tasks on stderr (only on a terminal)."""

    def __init__(self, total: int, enabled: bool):
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.started = time.perf_counter()
        self.last = 0.0

    def __call__(self, done: int, failed: int, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < REDRAW_S:
            return
        self.last = now
        frac = done / self.total if self.total else 1.0
        elapsed = now - self.started
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else math.nan
        filled = int(BAR_WIDTH * frac)
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        sys.stderr.write(f"\r  [{bar}] {done}/{self.total} tasks, {failed} failed, "
                         f"{rate:.2f} tasks/s, ETA {eta:.0f} s ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.last:
            sys.stderr.write("\r" + " " * LINE_WIDTH + "\r")
            sys.stderr.flush()
