"""Checkpointed runs (``--checkpoint-every``): segment by segment, with a restart file.

The restart file follows the run file's netCDF-4 conventions (dimension scales, see
:func:`write_checkpoint`), so the state of an interrupted run can be looked at with
xarray before it is resumed.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.integrate.events import EventRecord
from cdyn.engine.integrate.trajectory import Trajectory, WorkLimit
from cdyn.engine.interrupts import Interrupted, clear_pending, deferred
from cdyn.engine.io.hdf5 import (
    _text,
    open_result,
    root_format,
    set_attrs,
    write_atomic,
    write_dataset,
)
from cdyn.engine.io.netcdf import attach, describe, label_scale, make_scale
from cdyn.engine.run.result_file import write_events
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


def is_checkpoint(path: Path) -> bool:
    """Whether ``path`` is a cdyn checkpoint (its root ``format`` marker), the only kind of
    file a checkpointed run may replace or delete at its checkpoint name."""
    return root_format(path) == CHECKPOINT_FORMAT


def refuse_foreign_checkpoint_file(path: Path) -> None:
    """Refuse a checkpointed run whose checkpoint name holds a file cdyn did not write as
    a checkpoint (an earlier result written with ``-o x.checkpoint.h5``, or any other
    file): the run would overwrite it with a checkpoint and then delete it.

    Raises
    ------
    UsageError
        Names the file; nothing has been written.
    """
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"--checkpoint-every: the checkpoint name {path} is a folder; "
                         "choose another -o")
    if path.exists() and not is_checkpoint(path):
        raise UsageError(f"--checkpoint-every: {path} exists and is not a cdyn checkpoint "
                         "(a checkpointed run writes its checkpoint there and deletes it at "
                         "the end); move it or choose another -o")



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
            if saved["contacts"] is not None:  # the unilateral rows go on from there
                formulation.dynamics.contacts_saved = saved["contacts"]
    started = time.perf_counter()
    for k in range(first, count):
        ta, tb = bounds[k], bounds[k + 1]
        try:
            # A signal inside the segment's step loop is reported in ``seg`` (its partial
            # samples are the answer); one anywhere else between two segments (the next
            # integrator's setup, the restart state, the checkpoint write) lands in the
            # except below. Either way the run ends "interrupted" with what it has, and
            # writes it: a checkpointed run's partial result is never lost to the moment
            # a scheduler's SIGTERM happens to arrive.
            inside = times[(times < tb) & (times > ta)] if k else times[times < tb]
            boundary_is_sample = bool(np.any(times == tb))
            steps_left = options.max_steps - traj.n_steps
            wall_left = options.max_wall_time - wall_before - (time.perf_counter() - started)
            seg = integrate(ta, y, tb, np.append(inside, tb), max(steps_left, 0), wall_left)
            with deferred():  # a segment is added whole (samples, counters) or not at all
                _add_segment(traj, seg, tb, boundary_is_sample)
            if seg.stopped_by is not None:  # a stop event ends the whole run
                traj.stop(seg.stopped_by)
                break
            if seg.status != "ok":
                traj.status, traj.message = seg.status, seg.message
                traj.interrupt_exit_code = seg.interrupt_exit_code
                traj.cause, traj.limit = seg.cause, seg.limit
                if seg.limit is WorkLimit.MAX_STEPS:  # the segment saw only what was left
                    traj.message = (f"stopped at t={seg.t_last:.17g}: reached "
                                    f"simulate.max_steps = {options.max_steps}")
                break
            q_b, q_dot_b = np.array(seg.q[-1], dtype=float), np.array(seg.q_dot[-1], dtype=float)
            work_b = float(seg.work[-1]) if len(seg.work) else 0.0
            y = formulation.initial(tb, q_b, q_dot_b, work_b)
            if k + 1 < count:
                contacts = getattr(formulation.dynamics, "contacts", None)
                write_checkpoint(checkpoint.path, input_sha256, k + 1, tb, q_b, q_dot_b,
                                 traj, wall_before + time.perf_counter() - started,
                                 formulation.model.coordinates,
                                 work_b if len(seg.work) else None,
                                 contacts.snapshot() if contacts is not None else None)
        except Interrupted as exc:
            # Inside the checkpoint write its temporary is removed and the previous
            # checkpoint stays; the partial result is the segments added so far.
            clear_pending()
            reached = traj.t_last if math.isfinite(traj.t_last) else ta
            traj.status = "interrupted"
            traj.message = f"interrupted by {exc.signal_name} at t={reached:.17g}"
            traj.interrupt_exit_code = exc.exit_code
            break
    return traj


def _add_segment(traj: Trajectory, seg: Trajectory, tb: float,
                 boundary_is_sample: bool) -> None:
    """Append one segment's samples, steps, events and counters to the run's ``traj``
    (its boundary sample only when tb is a requested sample time: the next segment
    starts there)."""
    keep = [i for i, ts in enumerate(seg.t) if ts < tb or boundary_is_sample]
    traj.t.extend(seg.t[i] for i in keep)
    traj.q.extend(np.array(seg.q[i], dtype=float) for i in keep)
    traj.q_dot.extend(np.array(seg.q_dot[i], dtype=float) for i in keep)
    if len(seg.work):  # the energy balance's W runs on across the boundaries
        traj.work.extend(float(seg.work[i]) for i in keep)
    for key in COUNTERS:
        setattr(traj, key, getattr(traj, key) + getattr(seg, key))
    traj.stepping_s += seg.stepping_s  # this process's segments, as integrate_s
    traj.steps = list(traj.steps) + list(seg.steps)
    traj.jacobian, traj.t_last = seg.jacobian, seg.t_last
    traj.newton_solve = seg.newton_solve
    traj.events.extend(seg.events)  # each segment's, kept across the segments
    traj.contact_changes.extend(seg.contact_changes)  # (unilateral rows' active sets)
    traj.impacts.extend(seg.impacts)


def write_checkpoint(path: Path, input_sha256: str, segment: int, t: float, q, q_dot,
                     traj: Trajectory, wall_s: float, names=None,
                     work: float | None = None, contacts: dict | None = None) -> None:
    """Write the restart file after ``segment`` segments (atomically: the previous one
    stays until the rename).

    The file is laid out as a run file (:mod:`cdyn.engine.io.netcdf`), so that
    ``xarray.open_datatree(path, engine="h5netcdf")`` reads a checkpoint of an
    interrupted run: root ``q(coordinate)``, ``q_dot(coordinate)`` (the boundary state)
    and ``steps(step, step_column)``; group ``samples``: ``t(t)``, ``q(t, coordinate)``,
    ``q_dot(t, coordinate)``, and with the energy balance root ``work`` (a scalar: W at
    the boundary) and ``samples/work(t)``. Only labels are added: :func:`read_checkpoint`
    reads the same datasets as before.

    Parameters
    ----------
    q, q_dot : array_like, shape (n,)
        The state at the boundary t.
    traj : Trajectory
        The samples and steps so far.
    names : sequence of str, shape (n,), optional
        The coordinate names (``q[0]``, ``q[1]``, ... when not given).
    work : float, optional
        The energy balance's W at the boundary (None: the run keeps no balance; then
        neither ``work`` dataset is written).
    contacts : dict, optional
        The unilateral rows' state at the boundary (Contacts.snapshot), with the
        Trajectory's active sets and impacts so far: group ``contacts``
        (:func:`_write_contacts`).
    """
    n = len(q)
    names = list(names) if names is not None else [f"q[{i}]" for i in range(n)]

    def fill(f):
        set_attrs(f, {"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_FORMAT_VERSION,
                      "input_sha256": input_sha256, "segment": segment, "t": t,
                      "wall_s": wall_s, "counters": {k: getattr(traj, k) for k in COUNTERS},
                      "jacobian": traj.jacobian})
        write_dataset(f, "q", q)
        write_dataset(f, "q_dot", q_dot)
        write_dataset(f, "samples/t", np.asarray(traj.t, dtype=float))
        if work is not None:
            write_dataset(f, "work", np.float64(work))
            write_dataset(f, "samples/work", np.asarray(traj.work, dtype=float))
        write_dataset(f, "samples/q", np.asarray(traj.q, dtype=float).reshape(-1, n))
        write_dataset(f, "samples/q_dot", np.asarray(traj.q_dot, dtype=float).reshape(-1, n))
        write_dataset(f, "steps", np.asarray(list(traj.steps), dtype=float).reshape(-1, 2))
        if traj.events:  # the events of the segments so far (the run file's group)
            write_events(f, traj.events, names)
        if contacts is not None:
            _write_contacts(f, contacts, traj)
        _netcdf_layout(f, names)

    write_atomic(path, fill)


def _write_contacts(f, contacts: dict, traj: Trajectory) -> None:
    """Group ``contacts`` of a checkpoint (k unilateral rows), every dataset float64:
    ``active`` (k,) 0/1; ``history_row``, ``history_t``: each row's impact times since
    its last contact (the Zeno ratio test of a sequence that crosses the boundary);
    ``pending_t``, ``pending_row``: Zeno contacts dated after it; ``changes_t`` (c,),
    ``changes_active`` (c, k): the active sets so far; ``impacts_t``,
    ``impacts_delta_T`` (i,), ``impacts_lam`` (i, k): the impacts so far."""
    k = len(contacts["active"])
    history = [(i, t) for i, times in enumerate(contacts["history"]) for t in times]
    data = {
        "active": np.asarray(contacts["active"], dtype=float),
        "history_row": [i for i, _ in history], "history_t": [t for _, t in history],
        "pending_t": [t for t, _ in contacts["pending"]],
        "pending_row": [i for _, i in contacts["pending"]],
        "changes_t": [t for t, _ in traj.contact_changes],
        "changes_active": np.asarray([a for _, a in traj.contact_changes],
                                     dtype=float).reshape(-1, k),
        "impacts_t": [t for t, _, _ in traj.impacts],
        "impacts_delta_T": [d for _, d, _ in traj.impacts],
        "impacts_lam": np.asarray([lam for _, _, lam in traj.impacts],
                                  dtype=float).reshape(-1, k)}
    for key, value in data.items():
        write_dataset(f, f"contacts/{key}", value)


def _read_contacts(f, traj: Trajectory) -> dict | None:
    """The rows' state of group ``contacts`` (None without), the Trajectory's active
    sets and impacts restored into ``traj``."""
    if "contacts" not in f:
        return None
    g = {key: f[f"contacts/{key}"][()] for key in f["contacts"]}
    active = g["active"].astype(bool)
    k = len(active)
    history: list[list[float]] = [[] for _ in range(k)]
    for i, t in zip(g["history_row"], g["history_t"], strict=True):
        history[int(i)].append(float(t))
    traj.contact_changes = [(float(t), tuple(bool(a) for a in row)) for t, row in zip(
        g["changes_t"], g["changes_active"].reshape(-1, k), strict=True)]
    traj.impacts = [(float(t), float(d), np.array(lam, dtype=float)) for t, d, lam in zip(
        g["impacts_t"], g["impacts_delta_T"], g["impacts_lam"].reshape(-1, k), strict=True)]
    return {"active": active, "history": history,
            "pending": [(float(t), int(i)) for t, i in zip(g["pending_t"], g["pending_row"],
                                                            strict=True)]}


def _netcdf_layout(f, names: list[str]) -> None:
    """Dimension scales and descriptions of a checkpoint (the run file's conventions)."""
    coordinate = label_scale(f, "coordinate", names, {"long_name": "generalized coordinate"})
    step = label_scale(f, "step", range(f["steps"].shape[0]),
                       {"long_name": "accepted step (index)"})
    column = label_scale(f, "step_column", ["t", "h"],
                         {"long_name": "time t the step reached, step size h"})
    t = make_scale(f["samples/t"], "t", {"long_name": "time", "units": "[t]"})
    for key, long_name in (("q", "generalized coordinates q at the checkpoint time"),
                           ("q_dot", "generalized velocities q_dot at the checkpoint time")):
        attach(f[key], coordinate)
        describe(f[key], {"long_name": long_name,
                          "units": "[q]" if key == "q" else "[q]/[t]"})
    for key, long_name in (("q", "generalized coordinates q"),
                           ("q_dot", "generalized velocities q_dot")):
        ds = f[f"samples/{key}"]
        attach(ds, t, coordinate)
        describe(ds, {"long_name": f"{long_name} at the samples so far",
                      "units": "[q]" if key == "q" else "[q]/[t]"})
    if "work" in f:
        describe(f["work"], {"long_name": "work W of the non-potential forces at the "
                                          "checkpoint time", "units": "[E]"})
        attach(f["samples/work"], t)
        describe(f["samples/work"], {"long_name": "work W at the samples so far",
                                     "units": "[E]"})
    if "events" in f:
        for key in ("q", "q_dot"):
            attach(f[f"events/{key}"], f["events/event"], coordinate)
    attach(f["steps"], step, column)
    describe(f["steps"], {"long_name": "accepted steps so far (t reached, h)", "units": "[t]"})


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
        if "events" in f:
            g = f["events"]
            traj.events = [EventRecord(float(t), _text(name), _text(kind), q, q_dot)
                           for t, name, kind, q, q_dot in zip(
                               g["t"][()], g["name"][()], g["kind"][()], g["q"][()],
                               g["q_dot"][()], strict=True)]
        contacts = _read_contacts(f, traj)
        return {"segment": int(f.attrs["segment"]), "traj": traj, "contacts": contacts,
                "wall_s": float(f.attrs["wall_s"]), "q": f["q"][()], "q_dot": f["q_dot"][()],
                "work": float(np.ravel(f["work"][()])[0]) if "work" in f else 0.0}

