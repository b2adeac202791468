"""Streamed runs: above STREAM_MIN_SAMPLES output times the samples and the post-processed
datasets stay on disk (ArraySpool files), read and written block by block, so memory is
flat in the number of samples. The written data are bit-identical to an in-memory run's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdyn.engine.integrate.trajectory import Trajectory
from cdyn.engine.io.hdf5 import ArraySpool
from cdyn.engine.numeric.dynamics import ConstrainedDynamics
from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.run.postprocess import (
    _max_abs,
    growth_fits,
    growth_metrics,
    post_process,
    relative_metrics,
)
from cdyn.engine.run.relative_scales import RelativeScales

#: A run streams its samples through disk above this many output times: measured peak RSS
#: grew by ~400 MB per 10^6 samples (n = 2) when every sample was a Python list entry of
#: small arrays.
STREAM_MIN_SAMPLES = 100_000
#: Rows per block of the streamed post-processing and write.
STREAM_BLOCK_ROWS = 65536


def should_stream(n_times: int, checkpointed: bool, include: tuple[str, ...]) -> bool:
    """Whether a run of ``n_times`` output times streams (never with a checkpoint or
    ``q_recovered``, whose dependent set is chosen over the whole run)."""
    return not checkpointed and n_times > STREAM_MIN_SAMPLES and "q_recovered" not in include


class SampleStream:
    """Where a streamed run's drivers put their samples: a spool of rows
    [t, q (n), q_dot (n)] on disk, then W when the energy balance is kept (nw = 1)."""

    def __init__(self, n: int, nw: int = 0):
        self.n, self.nw = n, nw
        self.spool = ArraySpool(1 + 2 * n + nw, STREAM_BLOCK_ROWS)

    def append(self, t: float, q: np.ndarray, q_dot: np.ndarray,
               work: float | None = None) -> None:
        """One sample (the Python driver's sink)."""
        self.spool.append(np.concatenate(([t], q, q_dot, [work][:self.nw])))

    def extend(self, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray,
               work: np.ndarray | None = None) -> None:
        """A block of samples, t (k,), q and q_dot (k, n), work (k,) (the compiled
        driver's sink)."""
        cols = [t, q, q_dot] + ([work] if self.nw else [])
        self.spool.extend(np.column_stack(cols))

    def restart(self) -> None:
        """Drop what was streamed and start an empty spool (the run is done again)."""
        self.spool.close()
        self.spool = ArraySpool(1 + 2 * self.n + self.nw, STREAM_BLOCK_ROWS)


class SpoolView(Sequence):
    """Columns [start, stop) of a sample spool as a read-only sequence (what a
    Trajectory's t, q, q_dot lists are to their readers); ``scalar`` gives floats."""

    def __init__(self, spool, start: int, stop: int, scalar: bool = False):
        self.spool, self.start, self.stop, self.scalar = spool, start, stop, scalar

    def __len__(self) -> int:
        return len(self.spool)

    def __getitem__(self, k):
        if isinstance(k, slice):
            a, b, step = k.indices(len(self))
            rows = self.spool.read(a, b)[::step] if step > 0 else \
                np.asarray([self[i] for i in range(a, b, step)]).reshape(-1, self.spool.width)
        else:
            k = int(k) + (len(self) if int(k) < 0 else 0)
            if not 0 <= k < len(self):
                raise IndexError(k)
            rows = self.spool.read(k, k + 1)
        block = rows[:, self.start:self.stop]
        if self.scalar:
            block = block[:, 0]
        return block if isinstance(k, slice) else block[0]

    def __array__(self, dtype=None, copy=None):
        # block by block: only the selected columns are ever held whole
        out = np.empty((len(self), self.stop - self.start))
        for a in range(0, len(self), STREAM_BLOCK_ROWS):
            b = min(len(self), a + STREAM_BLOCK_ROWS)
            out[a:b] = self.spool.read(a, b)[:, self.start:self.stop]
        if self.scalar:
            out = out[:, 0]
        return out if dtype is None else out.astype(dtype)


def attach_spool(traj: Trajectory, spool, n: int) -> None:
    """Point traj.t, q, q_dot (and work) at the spool, first moving in samples that a
    driver without a sink (the compiled one) returned as lists."""
    nw = spool.width - 1 - 2 * n
    if len(traj.t):
        for a in range(0, len(traj.t), STREAM_BLOCK_ROWS):
            b = min(len(traj.t), a + STREAM_BLOCK_ROWS)
            cols = [np.asarray(traj.t[a:b], dtype=float),
                    np.asarray(traj.q[a:b], dtype=float).reshape(-1, n),
                    np.asarray(traj.q_dot[a:b], dtype=float).reshape(-1, n)]
            if nw:
                cols.append(np.asarray(traj.work[a:b], dtype=float))
            spool.extend(np.column_stack(cols))
    traj.t = SpoolView(spool, 0, 1, scalar=True)
    traj.q = SpoolView(spool, 1, 1 + n)
    traj.q_dot = SpoolView(spool, 1 + n, 1 + 2 * n)
    traj.work = SpoolView(spool, 1 + 2 * n, 2 + 2 * n, scalar=True) if nw else []


def post_process_streamed(spec, model: NumericModel, dynamics: ConstrainedDynamics, traj,
                           residuals=None, energy0: float | None = None) -> dict:
    """:func:`~cdyn.engine.run.postprocess.post_process` block by block, each dataset
    into its own ArraySpool.

    Every value is computed per sample as in the whole-run version, and the metrics are
    combined exactly (maxima of maxima; the invariant drift against the first sample), so
    the written data are bit-identical to an in-memory run's."""
    N = len(traj.t)
    out: dict = {}
    metrics: dict = {}
    ref = None
    max_B = 0.0  # max |B| so far
    scales = RelativeScales(model.n, len(model.invariant_names), N)
    growth = growth_fits(model, float(traj.t[0]), float(traj.t[N - 1])) if N else {}
    for a in range(0, N, STREAM_BLOCK_ROWS):
        b = min(N, a + STREAM_BLOCK_ROWS)
        # the unilateral rows' active sets of the whole run: each block's samples read
        # the set in force at their times
        part = Trajectory(t=traj.t[a:b], q=traj.q[a:b], q_dot=traj.q_dot[a:b],
                          work=traj.work[a:b] if len(traj.work) else [],
                          contact_changes=traj.contact_changes)
        chunk = post_process(spec, model, dynamics, part, residuals, growth, energy0, scales,
                             offset=a)
        for key, value in chunk.pop("metrics").items():
            if key.startswith("max_abs_"):
                metrics[key] = max(metrics.get(key, value), value)
            elif key.startswith("final_abs_"):
                metrics[key] = value
        if "energy" in chunk:
            if energy0 is None:  # E at the run's first sample, as in memory
                energy0 = float(chunk["energy"][0])
            max_B = max(max_B, _max_abs(chunk["energy_balance"]))
        inv = chunk["invariants"]
        if ref is None:
            ref = inv[0].copy()
            max_drift = np.zeros(len(ref))
        if len(ref):
            max_drift = np.fmax(max_drift, np.max(np.abs(inv - ref), axis=0))
        for key, arr in chunk.items():
            arr = np.asarray(arr, dtype=float)
            if arr.ndim == 2 and arr.shape[1] == 0:
                out[key] = np.empty((N, 0))  # nothing to store
                continue
            if key not in out:
                out[key] = ArraySpool(1 if arr.ndim == 1 else arr.shape[1], STREAM_BLOCK_ROWS)
            out[key].extend(arr)
    metrics.update(growth_metrics(growth))
    if N:
        metrics.update(relative_metrics(scales, model.invariant_names, max_drift, ref,
                                        max_B if model.has_energy else None))
    out["metrics"] = metrics
    return out



def column_max_abs(q, q_dot, n: int) -> np.ndarray:
    """max |q_i|, max |q_dot_i| over the samples, shape (1, 2n); reads streamed
    (ArraySpool) data block by block."""
    out = np.zeros((1, 2 * n))
    for j, arr in enumerate((q, q_dot)):
        if isinstance(arr, (np.ndarray, list)):
            block = np.abs(np.asarray(arr, dtype=float).reshape(-1, n))
            out[0, j * n:(j + 1) * n] = np.nanmax(block, axis=0, initial=0.0)
            continue
        for a in range(0, len(arr), STREAM_BLOCK_ROWS):
            block = np.abs(arr.read(a, min(len(arr), a + STREAM_BLOCK_ROWS)).reshape(-1, n))
            out[0, j * n:(j + 1) * n] = np.maximum(out[0, j * n:(j + 1) * n],
                                                   np.nanmax(block, axis=0, initial=0.0))
    return out

