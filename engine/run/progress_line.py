"""The one-line progress display of `cdyn run` on a terminal (simulated time, rate, ETA)."""

from __future__ import annotations

import sys
import time

#: The progress line is redrawn at most this often (s).
PROGRESS_INTERVAL_S = 0.25


class ProgressLine:
    """A one-line progress display on a terminal (simulated time, rate, ETA)."""

    def __init__(self, t0: float, t1: float, enabled: bool):
        self.t0, self.t1 = t0, t1
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()
        self.last = 0.0

    def __call__(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < PROGRESS_INTERVAL_S:
            return
        self.last = now
        done = (t - self.t0) / (self.t1 - self.t0)
        elapsed = now - self.start
        eta = elapsed * (1 - done) / done if done > 0 else float("nan")
        rate = (t - self.t0) / elapsed if elapsed > 0 else 0.0
        sys.stderr.write(f"\r  t = {t:.6g} / {self.t1:.6g}  {100 * done:5.1f}%  "
                         f"{rate:.3g} s/s  ETA {eta:.1f} s ")
        sys.stderr.flush()

    def close(self):
        if self.enabled and self.last:
            sys.stderr.write("\r" + " " * 70 + "\r")
            sys.stderr.flush()

