"""Growth rates of constraint and invariant drift over a run.

The paper's Sec. 2 explains why the holonomic residual of the `standard` formulation grows:
the "shadow" equation phi_ddot = 0 is Lyapunov-unstable, so every local error in phi_dot
is integrated once more into phi. How fast it grows says more than its final value: a
running maximum that grows like (t - t0)^k with k ~ 1 is a constant bias in phi_dot, k ~ 1.5
a random walk of rounding errors in phi_dot, k ~ 2 a steadily growing phi_dot.

:class:`GrowthFit` measures k as the least-squares slope of log(running max |v|) against
log(t - t0) at knots spread logarithmically over the last two decades of the horizon. It
accepts samples block by block, so a streamed run (samples kept on disk) gets the same
value as an in-memory one.
"""

from __future__ import annotations

import math

import numpy as np

#: Knots from this fraction of the horizon to its end (two decades)...
GROWTH_FIRST_KNOT = 1e-2
#: ...this many of them, logarithmically spaced.
GROWTH_KNOTS = 41
#: A fit needs at least this many knots with a nonzero running maximum...
GROWTH_MIN_KNOTS = 8
#: ...and at least this many samples (fewer do not resolve a growth law).
GROWTH_MIN_SAMPLES = 20
#: Running maxima below this are taken as exactly zero (no growth to measure).
GROWTH_FLOOR = 1e-300


class GrowthFit:
    """The log-log growth exponent of the running maximum of |v(t)| over a run.

    Parameters
    ----------
    t0, t1 : float
        Start and (planned) end of the run: the knots are t0 + (t1 - t0) * 10^[-2 .. 0].
    from_first : bool
        Measure v - v(first sample) (the drift of an invariant) instead of v.
    """

    def __init__(self, t0: float, t1: float, from_first: bool = False):
        self.from_first = from_first
        self.reference: np.ndarray | None = None
        self.t0 = float(t0)
        span = float(t1) - self.t0
        self.knots = self.t0 + span * np.logspace(math.log10(GROWTH_FIRST_KNOT), 0.0,
                                                  GROWTH_KNOTS) if span > 0 else np.zeros(0)
        self.envelope = np.full(len(self.knots), np.nan)  # running max at each knot
        self.running_max = 0.0
        self.last_t = -math.inf
        self.n_samples = 0

    def update(self, t: np.ndarray, values: np.ndarray) -> None:
        """Add a block of samples.

        Parameters
        ----------
        t : ndarray, shape (N,)
            Increasing sample times, later than those of earlier blocks.
        values : ndarray, shape (N,) or (N, k)
            The quantity at the samples (the maximum over its k components is used).
        """
        t = np.asarray(t, dtype=float)
        if not len(t):
            return
        v = np.asarray(values, dtype=float).reshape(len(t), -1)
        if self.from_first:
            if self.reference is None:
                self.reference = v[0].copy()
            v = v - self.reference
        v = np.abs(v)
        v = v.max(axis=1) if v.shape[1] else np.zeros(len(t))
        v = np.where(np.isfinite(v), v, np.inf)
        envelope = np.maximum.accumulate(np.maximum(v, self.running_max))
        # Knots in (last_t, t[-1]] take the envelope at the last sample at or before them.
        inside = (self.knots > self.last_t) & (self.knots <= t[-1]) & (self.knots >= t[0])
        idx = np.searchsorted(t, self.knots[inside], side="right") - 1
        self.envelope[inside] = envelope[idx]
        # Knots between the previous block and this one's first sample keep the old max.
        gap = (self.knots > self.last_t) & (self.knots < t[0])
        self.envelope[gap] = self.running_max
        self.running_max = float(envelope[-1])
        self.last_t = float(t[-1])
        self.n_samples += len(t)

    def exponent(self) -> float | None:
        """The fitted k of running max |v| ~ (t - t0)^k, or None when it cannot be fitted
        (too short a run, too few samples, or v identically zero)."""
        ok = np.isfinite(self.envelope) & (self.envelope > GROWTH_FLOOR)
        if ok.sum() < GROWTH_MIN_KNOTS or self.n_samples < GROWTH_MIN_SAMPLES:
            return None
        x = np.log(self.knots[ok] - self.t0)
        y = np.log(self.envelope[ok])
        return float(np.polyfit(x, y, 1)[0])
