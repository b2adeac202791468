"""Checkpointed runs (``--checkpoint-every``): segment by segment, with a restart file."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.integrate.trajectory import Trajectory, WorkLimit
from cdyn.engine.interrupts import Interrupted, clear_pending
from cdyn.engine.io.hdf5 import _text, open_result, set_attrs, write_atomic, write_dataset
from cdyn.engine.spec.options import SimulateOptions

CHECKPOINT_FORMAT = "cdyn.checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
#: The Trajectory counters a checkpoint keeps (summed over the segments).
COUNTERS = ("n_steps", "n_restarts", "nfev", "njev", "nlu")


@dataclass
class Checkpoint:
    """Segment-by-segment integration with a restart file (``--checkpoint-every``).

    Attributes
    ----------
    every : float
        Simulated time between checkpoints; the integrator is restarted at every boundary
        t_start + k * every, in an uninterrupted run and in a resumed one alike, so that a
        resumed run is bit-identical to the uninterrupted checkpointed run (and equal to a
        plain run to the tolerance only: the restarts change the step sequence).
    path : Path
        The checkpoint file (written atomically after each segment).
    resume : bool
        Start from ``path`` when it exists and was written for the same input.
    """

    every: float
    path: Path
    resume: bool = False
    resumed_from: float | None = None


def checkpoint_path(output: Path) -> Path:
    """The checkpoint file of a result: ``<stem>.checkpoint.h5`` next to it."""
    output = Path(output)
    return output.with_name(f"{output.stem}.checkpoint.h5")



def integrate_segments(integrate: Callable[..., Trajectory], formulation, t0, y0, t1, times,
                       options: SimulateOptions, checkpoint: Checkpoint,
                       input_sha256: str) -> Trajectory:
    """Integrate [t0, t1] in segments of ``checkpoint.every``, restarting the integrator at
    every boundary from the boundary state and writing a checkpoint after each segment.

    ``integrate(ta, ya, tb, sample_times, max_steps, max_wall_time) -> Trajectory`` is
    one call of the run's backend.

    The restart state is taken from (q, q_dot) at the boundary, which the checkpoint
    stores exactly (float64), so the resumed and the uninterrupted run do the same
    arithmetic from there on. Step and wall-time budgets are shared by all segments.
    """
    every = checkpoint.every
    count = max(1, math.ceil((t1 - t0) / every - 1e-9))
    # t0 + k * every (not a running sum): the same boundaries in every run.
    bounds = [t0 + k * every for k in range(count)] + [t1]
    traj = Trajectory()
    first, y, wall_before = 0, np.array(y0, dtype=float), 0.0
    if checkpoint.resume:
        saved = read_checkpoint(checkpoint.path, input_sha256)
        if saved is not None:
            first, traj, wall_before = saved["segment"], saved["traj"], saved["wall_s"]
            checkpoint.resumed_from = bounds[first]
            y = formulation.initial(bounds[first], saved["q"], saved["q_dot"], saved["work"])
    started = time.perf_counter()
    for k in range(first, count):
        ta, tb = bounds[k], bounds[k + 1]
        inside = times[(times < tb) & (times > ta)] if k else times[times < tb]
        boundary_is_sample = bool(np.any(times == tb))
        steps_left = options.max_steps - traj.n_steps
        wall_left = options.max_wall_time - wall_before - (time.perf_counter() - started)
        seg = integrate(ta, y, tb, np.append(inside, tb), max(steps_left, 0), wall_left)
        keep = [i for i, ts in enumerate(seg.t) if ts < tb or boundary_is_sample]
        traj.t.extend(seg.t[i] for i in keep)
        traj.q.extend(np.array(seg.q[i], dtype=float) for i in keep)
        traj.q_dot.extend(np.array(seg.q_dot[i], dtype=float) for i in keep)
        if len(seg.work):  # the energy balance's W runs on across the boundaries
            traj.work.extend(float(seg.work[i]) for i in keep)
        for key in COUNTERS:
            setattr(traj, key, getattr(traj, key) + getattr(seg, key))
        traj.steps = list(traj.steps) + list(seg.steps)
        traj.jacobian, traj.t_last = seg.jacobian, seg.t_last
        if seg.status != "ok":
            traj.status, traj.message = seg.status, seg.message
            traj.interrupt_exit_code = seg.interrupt_exit_code
            traj.cause, traj.limit = seg.cause, seg.limit
            if seg.limit is WorkLimit.MAX_STEPS:  # the segment saw only what was left
                traj.message = (f"stopped at t={seg.t_last:.17g}: reached simulate.max_steps"
                                f" = {options.max_steps}")
            break
        q_b, q_dot_b = np.array(seg.q[-1], dtype=float), np.array(seg.q_dot[-1], dtype=float)
        work_b = float(seg.work[-1]) if len(seg.work) else 0.0
        try:
            y = formulation.initial(tb, q_b, q_dot_b, work_b)
            if k + 1 < count:
                write_checkpoint(checkpoint.path, input_sha256, k + 1, tb, q_b, q_dot_b,
                                  traj, wall_before + time.perf_counter() - started, work_b)
        except Interrupted as exc:
            # Between segments (mostly inside the checkpoint write, whose temporary is
            # removed; the previous checkpoint stays): the same partial result as a
            # signal inside a segment gives.
            clear_pending()
            traj.status = "interrupted"
            traj.message = f"interrupted by {exc.signal_name} at t={tb:.17g}"
            traj.interrupt_exit_code = exc.exit_code
            break
    return traj


def write_checkpoint(path: Path, input_sha256: str, segment: int, t: float, q, q_dot,
                      traj: Trajectory, wall_s: float, work: float = 0.0) -> None:
    def fill(f):
        set_attrs(f, {"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_FORMAT_VERSION,
                      "input_sha256": input_sha256, "segment": segment, "t": t,
                      "wall_s": wall_s, "counters": {k: getattr(traj, k) for k in COUNTERS},
                      "jacobian": traj.jacobian})
        write_dataset(f, "q", q)
        write_dataset(f, "q_dot", q_dot)
        write_dataset(f, "work", np.array([work]))
        write_dataset(f, "samples/work", np.asarray(traj.work, dtype=float))
        write_dataset(f, "samples/t", np.asarray(traj.t, dtype=float))
        n = len(q)
        write_dataset(f, "samples/q", np.asarray(traj.q, dtype=float).reshape(-1, n))
        write_dataset(f, "samples/q_dot", np.asarray(traj.q_dot, dtype=float).reshape(-1, n))
        write_dataset(f, "steps", np.asarray(list(traj.steps), dtype=float).reshape(-1, 2))

    write_atomic(path, fill)


def read_checkpoint(path: Path, input_sha256: str) -> dict | None:
    """The saved state of ``path`` (None when there is no checkpoint).

    Raises
    ------
    UsageError
        The checkpoint is unreadable or was written for another input.
    """
    if not Path(path).exists():
        return None
    with open_result(path, CHECKPOINT_FORMAT, "--resume") as f:
        if _text(f.attrs["input_sha256"]) != input_sha256:
            raise UsageError(f"--resume: {path} was written for another input (spec, "
                             "--set, options or --checkpoint-every differ); remove it or "
                             "run without --resume")
        traj = Trajectory()
        counters = json.loads(_text(f.attrs["counters"]))
        for key, value in counters.items():
            setattr(traj, key, int(value))
        traj.jacobian = _text(f.attrs["jacobian"])
        traj.t = f["samples/t"][()].tolist()
        traj.q = list(f["samples/q"][()])
        traj.q_dot = list(f["samples/q_dot"][()])
        traj.work = f["samples/work"][()].tolist() if "samples/work" in f else []
        traj.steps = [tuple(row) for row in f["steps"][()].tolist()]
        return {"segment": int(f.attrs["segment"]), "traj": traj,
                "wall_s": float(f.attrs["wall_s"]), "q": f["q"][()], "q_dot": f["q_dot"][()],
                "work": float(f["work"][0]) if "work" in f else 0.0}

