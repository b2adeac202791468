"""Sweeps that keep their trajectories in one store (``cdyn sweep --store``).

Instead of one result file per task, each worker keeps the trajectories of the chunk of
tasks it runs in memory (:func:`collect`) and, when the chunk ends, publishes them as one
part, ``DIR/trajectories.parts/part-<time>-<pid>-<random>.h5`` (:func:`finish_chunk`, the
executor's end-of-chunk step; written by :func:`cdyn.engine.io.sweep_store.write_part`:
compressed, fsynced once, renamed). Only then does the driver see the chunk's rows, so a
row it counts always has its trajectory on disk. At the end the driver combines the parts
into ``DIR/trajectories.h5`` (:func:`combine_store`), with a ``task`` dimension and the
swept inputs as coordinates on it.

Resume: a task whose row is in a whole part is done (:func:`read_done`; a wall-time budget
stop is computed again, as with task files). A worker killed in a chunk publishes no part
for it: its tasks are computed again by the next run, never half-read. ``--force`` removes
the parts first.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import uuid
from pathlib import Path

from cdyn.engine.batch.rows import Status
from cdyn.engine.batch.tasks import FORMAT_VERSION, Task
from cdyn.engine.errors import UsageError
from cdyn.engine.io.publish import TMP_PREFIX
from cdyn.engine.io.sweep_store import combine, read_index, write_part
from cdyn.engine.numeric.initial import constraint_labels
from cdyn.engine.numeric.rigid_body_frames import body_datasets
from cdyn.engine.run.result_file import BODY_LABELS, DESCRIPTIONS
from cdyn.engine.run.stream import SpoolView

#: The store of a sweep folder and the folder of its parts.
STORE_NAME = "trajectories.h5"
PARTS_DIR = "trajectories.parts"
#: The per-sample datasets of a run's data kept in the store: (name in the run's data,
#: name in the store, the run file's path for the description, the axis after time).
_SERIES = (("q", "q", "q", "coordinate"), ("q_dot", "q_dot", "q_dot", "coordinate"),
           ("holonomic", "residual_holonomic", "residuals/holonomic", "holonomic_constraint"),
           ("holonomic_rate", "residual_holonomic_rate", "residuals/holonomic_rate",
            "holonomic_constraint"),
           ("nonholonomic", "residual_nonholonomic", "residuals/nonholonomic",
            "nonholonomic_constraint"),
           ("energy", "energy", "energy", None), ("work", "work", "work", None),
           ("energy_balance", "energy_balance", "energy_balance", None),
           ("q_ddot", "q_ddot", "q_ddot", "coordinate"),
           ("constraint_force", "constraint_force", "constraint_force", "coordinate"),
           ("q_recovered", "q_recovered", "q_recovered", "coordinate"),
           ("multipliers", "multipliers", "multipliers", "constraint"))

#: The unilateral rows' per-sample datasets (samples x rows) kept as well: (name, what).
_UNILATERAL = (("unilateral_gap", "gap g of each unilateral row"),
               ("unilateral_active", "1 where the unilateral row is active (in contact)"),
               ("unilateral_force", "contact force of each unilateral row"))

#: A body's datasets (a run file's ``bodies/<name>/<key>``, derived from q and q_dot):
#: key -> (the store's dimension after time, long name with {name} the body's, units).
_BODIES = {"quaternion": ("quaternion", "unit quaternion of body {name} (scalar first)",
                          None),
           "omega_body": ("body_axis", "angular velocity of body {name} in its body frame",
                          "1/[t]"),
           "omega_world": ("world_axis", "angular velocity of body {name} in the world "
                           "frame", "1/[t]"),
           "euler_angles": ("euler_angle", "z-x-z Euler angles (phi, theta, psi) of body "
                            "{name}", "rad")}

#: The events of a run file (``events/<key>``) kept in the store as ``event_<key>``.
_EVENTS = ("t", "name", "kind", "q", "q_dot")

#: The trajectories and events of the chunk this thread runs, by input hash, and their
#: layout (a Dask worker may run chunks in several threads).
_CHUNK = threading.local()


def _new_layout() -> dict:
    return {"variables": {}, "labels": {}}


def _pending() -> dict:
    if not hasattr(_CHUNK, "arrays"):
        _CHUNK.arrays, _CHUNK.events, _CHUNK.layout = {}, {}, _new_layout()
    return _CHUNK.arrays


def collect(task: Task, sim) -> None:
    """Keep the trajectory of ``sim`` (a finished Simulation of ``task``) for the part of
    this chunk: every per-sample dataset a task file holds (spooled ones read back)."""
    arrays = _pending()
    layout = _CHUNK.layout
    data = sim.data
    names = list(sim.spec.coordinates)
    h_labels, v_labels = constraint_labels(sim.model.h, sim.model.u,
                                           sim.spec.constraint_names())
    labels = {"coordinate": names, "holonomic_constraint": h_labels,
              "nonholonomic_constraint": v_labels[sim.model.h:],
              "constraint": h_labels + v_labels[sim.model.h:]}
    import numpy as np

    out = {"t": _values(data["t"], column=0)}
    layout["variables"]["t"] = {"dims": ["t"], "long_name": "time", "units": "[t]"}
    for key, name, path, axis in _SERIES:
        if key not in data:
            continue
        values = _values(data[key])
        if values.ndim == 2 and values.shape[1] == 1 and axis is None:
            values = values[:, 0]  # (N,) datasets kept as a spool of width 1
        if values.ndim == 2 and not values.shape[1]:
            continue  # no nonholonomic rows: nothing to keep
        out[name] = values
        long_name, units = DESCRIPTIONS[path]
        layout["variables"][name] = {"dims": ["t"] + ([axis] if axis else []),
                                     "long_name": long_name, "units": units}
        if axis:
            layout["labels"][axis] = labels[axis]
    for key, what in _UNILATERAL:
        if key in data:  # rows of constraints.unilateral, by their names
            out[key] = _values(data[key])
            layout["variables"][key] = {"dims": ["t", "unilateral"], "long_name": what,
                                        "units": None}
            layout["labels"]["unilateral"] = [r.name for r in sim.spec.unilateral]
    if "invariants" in data:
        values = _values(data["invariants"])
        for j, name in enumerate(sim.model.invariant_names):
            out[f"invariant_{name}"] = values[:, j]
            layout["variables"][f"invariant_{name}"] = {
                "dims": ["t"], "long_name": f"invariant {name} (spec invariants.{name})",
                "units": "[I]"}
    for body in sim.spec.bodies:  # as a run file's bodies/<name>/*, from q and q_dot
        columns = [names.index(c) for c in body.quaternion]
        for key, values in body_datasets(out["q"], out["q_dot"], columns).items():
            axis, what, units = _BODIES[key]
            layout["variables"][f"body_{body.name}_{key}"] = {
                "dims": ["t", axis], "long_name": what.format(name=body.name),
                "units": units}
            layout["labels"][axis] = BODY_LABELS[key]
            out[f"body_{body.name}_{key}"] = values
    arrays[task.input_hash] = out
    if sim.spec.events or sim.spec.unilateral:  # a run file's `events` group, per task
        found = sim.traj.events
        n = len(names)
        _CHUNK.events[task.input_hash] = {
            "t": np.array([e.t for e in found], dtype=float),
            "name": [e.name for e in found], "kind": [e.kind for e in found],
            "q": np.array([e.q for e in found], dtype=float).reshape(-1, n),
            "q_dot": np.array([e.q_dot for e in found], dtype=float).reshape(-1, n)}
        layout["events"] = {key: dict(zip(("long_name", "units"),
                                          DESCRIPTIONS[f"events/{key}"], strict=True))
                            for key in _EVENTS}
        layout["labels"]["coordinate"] = names


def _values(src, column: int | None = None):
    """An in-memory array of a run's dataset (a streamed run's spool is read back)."""
    import numpy as np

    if isinstance(src, SpoolView):
        src = src.spool
    if hasattr(src, "read") and hasattr(src, "width"):  # an ArraySpool
        block = src.read(0, len(src))
        return block[:, column] if column is not None else block
    return np.asarray(src, dtype=float)


def finish_chunk(results: list[tuple], folder: str, files: bool = True,
                 store: bool = False) -> list[tuple]:
    """The end of a chunk (the executor calls it in the worker with the chunk's
    ``[(row, error), ...]``): in a store sweep, publish the chunk's part and return the
    rows; a part that cannot be written makes its rows "not run" (a re-run computes them).
    """
    arrays = _pending()
    events, layout = _CHUNK.events, _CHUNK.layout
    try:
        if not store:
            return results
        entries = []
        for row, error in results:
            if error is not None or row is None or row.get("unpublished") or \
                    row["status"] == Status.INTERRUPTED:
                continue
            entries.append({"input_hash": row["input_hash"], "row": row,
                            "arrays": arrays.pop(row["input_hash"], {}),
                            "events": events.pop(row["input_hash"], None)})
        if entries:
            parts = Path(folder) / PARTS_DIR
            try:
                parts.mkdir(exist_ok=True)
                write_part(parts / _part_name(), entries, layout)
            except (UsageError, OSError) as exc:
                message = str(exc) if isinstance(exc, UsageError) else \
                    f"cannot write {parts}: {exc.strerror or exc}"
                for entry in entries:
                    entry["row"].update(status=Status.FAILED, message=message,
                                        not_run=True, unpublished=True)
        return results
    finally:
        arrays.clear()
        events.clear()
        _CHUNK.layout = _new_layout()


def _part_name() -> str:
    """A new part's name: it sorts by creation time (a later part wins on resume)."""
    return f"part-{time.time_ns():020d}-{os.getpid()}-{uuid.uuid4().hex[:8]}.h5"


def part_paths(folder: Path) -> list[Path]:
    """The published parts of ``folder``, oldest first (temporaries left out)."""
    parts = Path(folder) / PARTS_DIR
    try:
        names = sorted(n for n in os.listdir(parts)
                       if n.startswith("part-") and n.endswith(".h5"))
    except OSError:
        return []
    return [parts / n for n in names]


def read_done(folder: Path) -> dict[str, dict]:
    """The rows of the tasks in whole parts, by input hash (a later part wins; a part
    that is not whole, such as one a crash cut short, is skipped)."""
    done: dict[str, dict] = {}
    for path in part_paths(folder):
        index = read_index(path)
        for digest, row in index or ():
            done[digest] = row
    return done


def remove_parts(folder: Path) -> None:
    """Remove every part (``--force``: every task is computed again)."""
    for path in part_paths(folder):
        with contextlib.suppress(OSError):
            path.unlink()


def remove_part_temporaries(folder: Path) -> None:
    """Remove the temporaries of parts whose writer was killed (driver only, under the
    folder lock, with no live local worker)."""
    for path in (Path(folder) / PARTS_DIR).glob(f"{TMP_PREFIX}*"):
        with contextlib.suppress(OSError):
            path.unlink()


def combine_store(folder: Path, tasks: list[Task]) -> int:
    """Write ``DIR/trajectories.h5`` from the parts: the tasks of this sweep that are
    done, in task order (see :func:`cdyn.engine.io.sweep_store.combine`); returns how many.

    Raises
    ------
    UsageError
        The store cannot be written.
    """
    coords: dict[str, list] = {"task": [t.index for t in tasks]}
    for task in tasks:
        for name in task.inputs():
            coords.setdefault(name, [])
    for task in tasks:
        inputs = task.inputs()
        for name in coords:
            if name != "task":
                coords[name].append(inputs.get(name, float("nan")))
    first = tasks[0] if tasks else None
    attrs = {"sweep_format_version": FORMAT_VERSION,
             "spec_name": first.spec_name if first else "",
             "spec_text": first.spec_text if first else "",
             "n_tasks": len(tasks)}
    return combine(Path(folder) / STORE_NAME, part_paths(folder),
                   [t.input_hash for t in tasks], coords, attrs)


__all__ = ["PARTS_DIR", "STORE_NAME", "collect", "combine_store", "finish_chunk",
           "read_done", "remove_part_temporaries", "remove_parts"]
