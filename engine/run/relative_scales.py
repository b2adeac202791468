"""The scales the relative metrics divide by: each the motion's own size of the quantity.

A relative figure whose reference is near zero reads as a failure: the double pendulum
released at 90 degrees has E(0) = 0, and max |B| / (max |E| + max |W|) printed 1.000 on a
run whose balance stayed at 8e-9 (E itself stays at 1e-9 all along). Dividing by
max(|I(0)|, 1) instead has the same trap for an invariant that starts at zero (angular
momentum from rest) and makes the figure depend on the units chosen. The scales here are
made of what the motion does, in the quantity's own units:

- the energy balance B = E - E(0) - W is relative to
  ``max T + max |V - V(0)| + max |W|``: the kinetic energy reached, the range of the
  potential part V = E - T, and the work done; each a size of the energy actually
  exchanged;
- the drift of an invariant I(t, q, q_dot) is relative to
  ``sum_j max |dI/dy_j| * (max y_j - min y_j)`` over the state y = (q, q_dot): to first
  order, how much I would change over the range of states the run visited if it were not
  conserved (the pendulum's energy: m g times the height range plus the kinetic range).

The gradients are exact where the model has them (a templated family's invariant, a sum
of one summand template: ``NumericModel.invariant_gradient``, O(N) a state), else forward
differences (2n + 1 evaluations of the invariants a state). The state's range is taken
over every sample; T and the gradients at about
:data:`SCALE_SAMPLES` samples of the whole run (every k-th by its index in the run, the
last included), so that their cost stays a small fraction of the post-processing at any
sample count, and a run post-processed block by block (streamed) picks the same samples
as one held in memory: its metrics are bit-identical.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Samples of a run at which the scales' ingredients are evaluated (the kinetic energy
#: needs M at each, the invariant gradient 2n + 1 invariant evaluations).
SCALE_SAMPLES = 64
#: Relative finite-difference step of the invariant gradients (a scale needs no more than
#: a few digits).
GRADIENT_RELATIVE_STEP = 1e-6
#: Largest stack of moved states evaluated in one call of the invariants (16 M doubles,
#: 128 MB): the gradient's memory is bounded whatever n, its arithmetic unchanged.
GRADIENT_BLOCK_DOUBLES = 1 << 24


class RelativeScales:
    """The running ingredients of the scales, block by block of samples.

    Parameters
    ----------
    n : int
        Coordinates.
    n_invariants : int
    total_samples : int
        Samples of the whole run (the blocks' rows are numbered across it).
    """

    def __init__(self, n: int, n_invariants: int, total_samples: int):
        self.n = n
        #: every stride-th sample of the run (and its last) is evaluated
        self.stride = max(1, -(-max(total_samples - 1, 1) // (SCALE_SAMPLES - 1)))
        self.total_samples = total_samples
        self.kinetic_max = 0.0
        self.potential_range = 0.0
        self.work_max = 0.0
        self.kinetic0: float | None = None
        self.energy0: float | None = None
        #: max |dI_k/dy_j| so far, shape (n_invariants, 2n), and y's range.
        self.gradient_max = np.zeros((n_invariants, 2 * n))
        self.y_min = np.full(2 * n, np.inf)
        self.y_max = np.full(2 * n, -np.inf)

    def rows(self, offset: int, count: int) -> np.ndarray:
        """The rows of a block of ``count`` samples, starting at the run's sample
        ``offset``, at which T and the gradients are evaluated."""
        index = np.arange(offset, offset + count)
        keep = (index % self.stride == 0) | (index == self.total_samples - 1)
        return np.flatnonzero(keep)

    def update_energy(self, kinetic: np.ndarray, energy: np.ndarray, work: np.ndarray,
                      energy0: float) -> None:
        """Add samples of T = q_dot^T M q_dot / 2, E and W (any subset of the run's
        samples, in time order; the run's first sample must come first)."""
        kinetic = np.asarray(kinetic, dtype=float)
        if not len(kinetic):
            return
        if self.kinetic0 is None:
            self.kinetic0, self.energy0 = float(kinetic[0]), float(energy0)
        potential_change = (np.asarray(energy, dtype=float) - self.energy0) \
            - (kinetic - self.kinetic0)
        self.kinetic_max = float(np.nanmax([self.kinetic_max, *np.abs(kinetic)]))
        self.potential_range = float(np.nanmax([self.potential_range,
                                                *np.abs(potential_change)]))
        self.work_max = float(np.nanmax([self.work_max,
                                         *np.abs(np.asarray(work, dtype=float))]))

    def update_invariants(self, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray,
                          invariants: Callable[[np.ndarray, np.ndarray, np.ndarray],
                                               np.ndarray], rows: np.ndarray,
                          gradient: Callable | None = None) -> None:
        """Add a block of samples: the state's range over all of them, and the invariant
        gradient at ``rows`` of them (exact where ``gradient`` gives it, else forward
        differences).

        Parameters
        ----------
        t : array, shape (N,)
        q, q_dot : array, shape (N, n)
        invariants : callable
            ``(t (K,), q (K, n), q_dot (K, n)) -> (K, n_invariants)``, all rows at once.
        rows : array of int
            From :meth:`rows`.
        gradient : callable, optional
            ``(t, q (n,), q_dot (n,)) -> (n_invariants, 2n)`` dI/dy at one state, or None
            where the model has no exact gradient (``NumericModel.invariant_gradient``).
            A templated family's, O(N) a state: the forward differences cost 2n
            evaluations of an O(N) sum at each row (37 s of a 45 s run of the ring of
            3000 beads, 400 s at 10 000).
        """
        if not len(t) or not self.gradient_max.shape[0]:
            return
        y = np.hstack([q, q_dot])
        self.y_min = np.fmin(self.y_min, np.nanmin(y, axis=0))
        self.y_max = np.fmax(self.y_max, np.nanmax(y, axis=0))
        if not len(rows):
            return
        base_y = y[rows]
        base_t = np.asarray(t, dtype=float)[rows]
        exact = None if gradient is None else \
            gradient(float(base_t[0]), base_y[0, :self.n], base_y[0, self.n:])
        if exact is not None:
            for k in range(len(rows)):
                G = exact if k == 0 else \
                    gradient(float(base_t[k]), base_y[k, :self.n], base_y[k, self.n:])
                G = np.where(np.isfinite(G), np.abs(G), 0.0)
                self.gradient_max = np.maximum(self.gradient_max, G)
            return
        self._forward_differences(invariants, base_t, base_y)

    def _forward_differences(self, invariants: Callable, base_t: np.ndarray,
                             base_y: np.ndarray) -> None:
        """max |dI/dy_j| at the states base_y (K, 2n) by forward differences."""
        width, K = 2 * self.n, len(base_t)
        steps = GRADIENT_RELATIVE_STEP * np.maximum(1.0, np.abs(base_y))  # (K, 2n)
        base_values = self._evaluate(invariants, base_t, base_y)         # (K, ninv)
        # the states with one y_j moved, a block of columns j at a time: one call per
        # block, its stack (block, K, 2n) at most GRADIENT_BLOCK_DOUBLES (all 2n columns at
        # once were (2n + 1) K 2n doubles: 8 GB for a family of 1000 beads)
        block = max(1, GRADIENT_BLOCK_DOUBLES // max(1, K * width))
        for start in range(0, width, block):
            columns = np.arange(start, min(width, start + block))
            stacked = np.repeat(base_y[None, :, :], len(columns), axis=0)
            stacked[np.arange(len(columns)), :, columns] += steps[:, columns].T
            values = self._evaluate(invariants, np.tile(base_t, len(columns)),
                                    stacked.reshape(-1, width))
            values = values.reshape(len(columns), K, -1)
            with np.errstate(invalid="ignore", over="ignore"):
                gradient = ((values - base_values[None])
                            / steps.T[columns][:, :, None])             # (block, K, ninv)
            finite = np.where(np.isfinite(gradient), np.abs(gradient), 0.0)
            self.gradient_max[:, columns] = np.maximum(self.gradient_max[:, columns],
                                                       finite.max(axis=1).T)

    def _evaluate(self, invariants: Callable, times: np.ndarray,
                  states: np.ndarray) -> np.ndarray:
        """The invariants (rows, n_invariants) at states (rows, 2n)."""
        return np.asarray(invariants(times, states[:, :self.n], states[:, self.n:]),
                          dtype=float).reshape(len(times), -1)

    def invariant_scale(self, k: int) -> float:
        """sum_j max |dI_k/dy_j| * range(y_j) (0 before any sample)."""
        span = np.where(np.isfinite(self.y_max - self.y_min), self.y_max - self.y_min, 0.0)
        return float(np.sum(self.gradient_max[k] * span))

    def energy_scale(self) -> float:
        """max T + max |V - V(0)| + max |W|."""
        return self.kinetic_max + self.potential_range + self.work_max


def relative(value: float, scale: float, fallback: float = 1.0) -> float:
    """``value / scale``, or ``value / fallback`` when the scale vanishes (a run at rest:
    nothing moved, so the motion gives no size to measure against)."""
    return value / scale if scale > 0 else value / fallback
