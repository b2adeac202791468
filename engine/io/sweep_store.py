"""A sweep's trajectory store: the parts workers publish and the one file they are combined
into (formats ``cdyn.sweep-store-part`` and ``cdyn.sweep-store``).

A **part** holds the trajectories of one chunk of tasks, as one worker computed them: per
task its input hash, its summary row (JSON) and its sample count, and per variable (``t``,
``q``, ``q_dot``, the residuals, ...) the tasks' samples one after the other along axis 0
(not compressed: see :data:`PART_GZIP`). It is written as every cdyn file is (a
temporary, fsynced, renamed, the folder fsynced;
:func:`~cdyn.engine.io.hdf5.write_atomic`): one fsync per chunk of tasks, and a part is
whole or absent. Appending chunk after chunk to one HDF5
file per worker would be cheaper by a file open, but a write killed half-way leaves
HDF5's metadata inconsistent and can take every earlier chunk of that file with it; a
part per chunk loses at most the chunk being written, which is then computed again.

The **store** (:func:`combine`) is one netCDF-4 file: a dimension ``task`` (its values the
task indices), the swept inputs as coordinates on it, and each variable as
``(task, t, ...)`` on the common output grid ``t`` when every task's times are the first
samples of the longest task's (a task that stopped early is NaN after its last sample),
else as ``(task, sample, ...)`` with ``t(task, sample)`` NaN-padded. ``n_samples(task)``
says how many samples of each task are real either way, ``status(task)`` how it ended. The
parts stay: they are the sweep's durable record (what a re-run resumes
from), the store is rebuilt from them at the end of every sweep.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from cdyn.engine.io.hdf5 import COMPLETE_ATTR, put_attr, write_atomic
from cdyn.engine.io.netcdf import attach, describe, label_scale, make_scale

PART_FORMAT = "cdyn.sweep-store-part"
STORE_FORMAT = "cdyn.sweep-store"
#: 2: parts and stores carry the tasks' events (a part of version 1 is computed again).
FORMAT_VERSION = 2
#: gzip level of the parts (0: not compressed) and of the store. The parts are written by
#: the workers between two tasks and read once by the driver: compressing them (level
#: 1) cost the workers 0.2 ms CPU per task of Example 1 (a 5 ms task) and the combine
#: their decompression, for parts 1.7 x smaller. The store is written once, while the
#: workers wait: level 4 took a fifth more of the combine's CPU than level 1 for a file
#: 2 % smaller. gzip rather than lzf so that netCDF-C readers open the store too.
PART_GZIP = 0
STORE_GZIP = 1
#: Bytes of one compressed chunk of a store variable (about: whole tasks per chunk).
STORE_CHUNK_BYTES = 1 << 20
#: Bytes of variables the combine assembles at once (each group of variables is read
#: from every part in one opening: fewer openings than a variable at a time, with the
#: memory still bounded for a sweep of many long trajectories).
COMBINE_MEMORY_BYTES = 256 << 20
#: The events of a run file (``events/<key>``), kept as ``event_<key>``.
_EVENT_KEYS = ("t", "name", "kind", "q", "q_dot")


def write_part(path: Path, entries: list[dict], layout: dict) -> None:
    """Publish the part ``path`` holding ``entries`` (atomically, fsynced).

    Parameters
    ----------
    path : Path
    entries : list of dict
        One per task: ``input_hash`` (str), ``row`` (dict, the summary row), ``arrays``
        (variable name -> float array of shape (N,) or (N, width); empty for a task that
        produced no trajectory).
    layout : dict
        Variable name -> ``{"dims": [...], ...}`` and ``labels`` (dimension name -> list of
        str): how :func:`combine` lays the variables out (JSON-serialisable).

    Raises
    ------
    UsageError
        The part cannot be written (the part is then absent).
    """
    counts = [_samples(e["arrays"]) for e in entries]
    names = [name for name in layout["variables"] if any(name in e["arrays"] for e in entries)]

    def fill(f):
        put_attr(f, "format", PART_FORMAT)
        put_attr(f, "format_version", FORMAT_VERSION)
        put_attr(f, "created_ns", int(time.time_ns()))
        put_attr(f, "layout", json.dumps(layout, sort_keys=True))
        _strings(f, "input_hash", [e["input_hash"] for e in entries])
        _strings(f, "row", [json.dumps(e["row"], sort_keys=True) for e in entries])
        f.create_dataset("n_samples", data=np.asarray(counts, dtype=np.int64))
        if layout.get("events"):
            _write_part_events(f, entries, len(layout["labels"]["coordinate"]))
        for name in names:
            width = _part_width(name, entries)
            blocks = [_column(e["arrays"].get(name), count, width)
                      for e, count in zip(entries, counts, strict=True)]
            data = np.concatenate(blocks) if blocks else np.empty((0, *width))
            f.create_dataset(name, data=data, chunks=(data.shape[0] > 0 and PART_GZIP > 0)
                             or None, **_gzip(PART_GZIP, data))

    write_atomic(path, fill)


def _write_part_events(f, entries: list[dict], n: int) -> None:
    """The events of a part's tasks, one after the other: ``n_events`` (tasks,) and
    ``event_t``, ``event_name``, ``event_kind`` (events,), ``event_q``, ``event_q_dot``
    (events, n)."""
    found = [e.get("events") or {"t": [], "name": [], "kind": [], "q": np.empty((0, n)),
                                 "q_dot": np.empty((0, n))} for e in entries]
    f.create_dataset("n_events", data=np.asarray([len(e["t"]) for e in found],
                                                 dtype=np.int64))
    for key in ("t", "q", "q_dot"):
        shape = (0,) if key == "t" else (0, n)
        f.create_dataset(f"event_{key}", data=np.concatenate(
            [np.asarray(e[key], dtype=float).reshape(-1, *shape[1:]) for e in found]
            + [np.empty(shape)]))
    for key in ("name", "kind"):
        _strings(f, f"event_{key}", [v for e in found for v in e[key]])


def read_index(path: Path) -> list[tuple[str, dict]] | None:
    """``[(input hash, row), ...]`` of a part, None when it is not a whole one
    (unreadable, of another format, without its ``complete`` flag)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            if not _whole(f, (PART_FORMAT,)):
                return None
            hashes = [_text(v) for v in f["input_hash"][()]]
            rows = [json.loads(_text(v)) for v in f["row"][()]]
    except (OSError, KeyError, ValueError, TypeError):
        return None
    return list(zip(hashes, rows, strict=True))


def combine(path: Path, sources: list[Path], order: list[str], coords: dict[str, list],
            attrs: dict) -> int:
    """Write the store ``path`` from the parts ``sources`` (a later part wins for a task
    found in several), one entry per input hash of ``order``, in that order.

    Each part is opened once for its index (hashes, rows, sample counts, times, events)
    and once per group of variables: the variables are assembled in memory (tasks x
    samples x width) as many at a time as fit in :data:`COMBINE_MEMORY_BYTES` (at least
    one), then written chunked by whole tasks and compressed.

    Parameters
    ----------
    path : Path
    sources : list of Path
        Parts, oldest first; unreadable ones are skipped.
    order : list of str
        The input hashes of the tasks, in task order (hashes found in no source are left
        out of the store).
    coords : dict of str to list
        Coordinates on ``task``, one value per entry of ``order``: ``task`` (the index)
        and the swept inputs.
    attrs : dict
        Root attributes (str, int or float values).

    Returns
    -------
    int
        The number of tasks in the store.

    Raises
    ------
    UsageError
        The store cannot be written (an earlier one stays).
    """
    import h5py

    where: dict[str, tuple[int, int]] = {}  # hash -> (source, position in it)
    layout: dict = {"variables": {}, "labels": {}}
    index: dict[int, dict] = {}  # source -> what its index holds
    for k, source in enumerate(sources):
        try:
            with h5py.File(source, "r") as f:
                if not _whole(f, (PART_FORMAT,)):
                    continue  # a torn or foreign file: its tasks are computed again
                part = {"hashes": [_text(v) for v in f["input_hash"][()]],
                        "layout": json.loads(_text(f.attrs["layout"])),
                        "rows": f["row"][()], "counts": f["n_samples"][()],
                        "t": f["t"][()] if "t" in f else np.empty(0),
                        "names": set(f.keys())}
                if "n_events" in f:
                    part["events"] = {key: f[f"event_{key}"][()] for key in _EVENT_KEYS}
                    part["n_events"] = f["n_events"][()]
        except (OSError, KeyError, ValueError, TypeError):
            continue
        index[k] = part
        layout["variables"].update(part["layout"]["variables"])
        layout["labels"].update(part["layout"]["labels"])
        layout["events"] = layout.get("events") or part["layout"].get("events")
        for position, digest in enumerate(part["hashes"]):
            where[digest] = (k, position)
    kept = [i for i, digest in enumerate(order) if digest in where]
    picks = _picks(order, kept, where)
    n_samples = np.zeros(len(kept), dtype=np.int64)
    rows = np.full(len(kept), "", dtype=object)
    t_rows: list = [None] * len(kept)
    offsets = {k: np.concatenate([[0], np.cumsum(part["counts"])]).astype(np.int64)
               for k, part in index.items()}
    for k, pairs in picks.items():
        part, starts = index[k], offsets[k]
        for position, j in pairs:
            n_samples[j] = part["counts"][position]
            t_rows[j] = part["t"][starts[position]:starts[position + 1]]
            rows[j] = _text(part["rows"][position])
    hashes = [order[i] for i in kept]
    longest = max(range(len(kept)), key=lambda j: n_samples[j], default=None)
    n_max = int(n_samples[longest]) if longest is not None else 0
    grid = t_rows[longest] if longest is not None else np.empty(0)
    shared = all(np.array_equal(t, grid[:len(t)]) for t in t_rows)
    time_dim = "t" if shared else "sample"
    task_index = np.asarray([coords["task"][i] for i in kept], dtype=np.int64)

    def fill(f):
        for key, value in {"format": STORE_FORMAT, "format_version": FORMAT_VERSION,
                           "time_layout": "common grid t" if shared else
                           "per-task t(task, sample)", **attrs}.items():
            put_attr(f, key, value)
        f.create_dataset("task", data=task_index)
        task = make_scale(f["task"], "task", {"long_name": "sweep task (its index)"})
        scales = {"task": task}
        if shared:
            f.create_dataset("t", data=np.asarray(grid, dtype=float))
            scales["t"] = make_scale(f["t"], "t", {"long_name": "time", "units": "[t]"})
        else:
            scales["sample"] = label_scale(f, "sample", list(range(n_max)),
                                           {"long_name": "output sample (per task)"})
        for dim, labels in layout["labels"].items():
            if labels:
                scales[dim] = label_scale(f, dim, labels)
        swept = [name for name in coords if name != "task"]
        for name in swept:
            f.create_dataset(name, data=np.asarray([coords[name][i] for i in kept],
                                                   dtype=float))
            attach(f[name], task)
            describe(f[name], {"long_name": f"swept input {name}"})
        _strings(f, "input_hash", hashes)
        f.create_dataset("n_samples", data=n_samples)
        status = [json.loads(r).get("status", "") for r in rows]
        _strings(f, "status", status)
        coordinates = " ".join(swept)  # CF: the swept inputs are coordinates on task
        for name, what in (("input_hash", "input hash of the task"),
                           ("n_samples", "samples of the task's trajectory (the rest NaN)"),
                           ("status", "how the task ended (ok, failed)")):
            attach(f[name], task)
            describe(f[name], {"long_name": what, "coordinates": coordinates or None})
        if layout.get("events"):
            _store_events(f, layout["events"], index, picks, task_index, scales,
                          coordinates)
        variables = dict(layout["variables"])
        if shared:
            variables.pop("t", None)
        else:
            variables["t"] = {"dims": ["t"], "long_name": "time", "units": "[t]"}
        for group in _groups(variables, scales, len(kept), n_max):
            data = _assemble(group, variables, sources, index, picks, offsets,
                             n_samples, n_max, scales)
            for name in group:
                _write_variable(f, name, variables[name], data.pop(name), scales,
                                time_dim, coordinates)

    write_atomic(path, fill)
    return len(kept)


def _picks(order: list[str], kept: list[int], where: dict) -> dict[int, list]:
    """Source -> [(position in it, position in the store), ...] of the kept tasks."""
    picks: dict[int, list[tuple[int, int]]] = {}
    for j, i in enumerate(kept):
        k, position = where[order[i]]
        picks.setdefault(k, []).append((position, j))
    return picks


def _width(spec: dict, scales: dict) -> tuple:
    return tuple(len(scales[d]) for d in spec["dims"][1:])


def _groups(variables: dict, scales: dict, n_tasks: int, n_max: int) -> list[list[str]]:
    """The variables in groups of about :data:`COMBINE_MEMORY_BYTES` assembled (each
    group read from every part in one opening; a variable larger than that alone)."""
    groups, size = [[]], 0
    for name, spec in variables.items():
        nbytes = 8 * n_tasks * n_max * int(np.prod(_width(spec, scales), dtype=np.int64))
        if groups[-1] and size + nbytes > COMBINE_MEMORY_BYTES:
            groups.append([])
            size = 0
        groups[-1].append(name)
        size += nbytes
    return [g for g in groups if g]


def _assemble(group: list[str], variables: dict, sources, index, picks, offsets,
              n_samples, n_max, scales) -> dict:
    """The variables of ``group`` as (task, time, ...) arrays, NaN-padded."""
    import h5py

    data = {name: np.full((len(n_samples), n_max, *_width(variables[name], scales)),
                          math.nan) for name in group}
    for k, pairs in picks.items():
        present = [name for name in group if name in index[k]["names"]]
        if not present:
            continue
        starts = offsets[k]
        with h5py.File(sources[k], "r") as src:
            for name in present:
                block = src[name][()]
                out = data[name]
                for position, j in pairs:
                    out[j, :n_samples[j]] = block[starts[position]:starts[position + 1]]
    return data


def _write_variable(f, name, spec, data, scales, time_dim, coordinates) -> None:
    """One variable of the store, (task, time, ...), chunked by whole tasks."""
    extra = [d for d in spec["dims"][1:]]
    per_task = max(1, STORE_CHUNK_BYTES // max(1, data[0].nbytes if len(data) else 1))
    chunks = (min(len(data), per_task), *data.shape[1:]) if data.size else None
    f.create_dataset(name, data=data, chunks=chunks, **_gzip(STORE_GZIP, data))
    attach(f[name], scales["task"], scales[time_dim], *(scales[d] for d in extra))
    describe(f[name], {"long_name": spec.get("long_name"), "units": spec.get("units"),
                       "coordinates": coordinates or None})


def _store_events(f, described: dict, index, picks, task_index, scales,
                  coordinates) -> None:
    """The events of every task, flat along the dimension ``event`` in task order (each
    task's in time order): ``event_task`` (the task index of each event, a coordinate on
    ``event``), ``event_t``, ``event_name``, ``event_kind``, ``event_q``,
    ``event_q_dot``; and ``n_events(task)``."""
    slices: list = [None] * len(task_index)  # store position -> (source, a, b)
    for k, pairs in picks.items():
        part = index[k]
        if "n_events" not in part:
            continue
        starts = np.concatenate([[0], np.cumsum(part["n_events"])]).astype(np.int64)
        for position, j in pairs:
            slices[j] = (k, int(starts[position]), int(starts[position + 1]))
    counts = np.asarray([s[2] - s[1] if s is not None else 0 for s in slices],
                        dtype=np.int64)
    n = len(scales["coordinate"]) if "coordinate" in scales else 0
    pieces: dict[str, list] = {key: [] for key in _EVENT_KEYS}
    for s in slices:
        if s is None:
            continue
        k, a, b = s
        for key in _EVENT_KEYS:
            pieces[key].append(index[k]["events"][key][a:b])
    f.create_dataset("n_events", data=counts)
    attach(f["n_events"], scales["task"])
    describe(f["n_events"], {"long_name": "events of the task (its entries along event)",
                             "coordinates": coordinates or None})
    event = label_scale(f, "event", list(range(int(counts.sum()))),
                        {"long_name": "event (all tasks', in task order, then time order)"})
    f.create_dataset("event_task", data=np.repeat(task_index, counts))
    attach(f["event_task"], event)
    describe(f["event_task"], {"long_name": "task of the event (its index)"})
    for key in _EVENT_KEYS:
        name = f"event_{key}"
        if key in ("name", "kind"):
            _strings(f, name, [_text(v) for block in pieces[key] for v in block])
        else:
            shape = (0,) if key == "t" else (0, n)
            f.create_dataset(name, data=np.concatenate(
                [np.asarray(b, dtype=float).reshape(-1, *shape[1:]) for b in pieces[key]]
                + [np.empty(shape)]))
        attach(f[name], event, *((scales["coordinate"],) if key in ("q", "q_dot") else ()))
        describe(f[name], {**described.get(key, {}), "coordinates": "event_task"})


def _whole(f, formats: tuple) -> bool:
    """Whether ``f`` is a whole file of one of ``formats`` (this version, complete)."""
    return (_text(f.attrs.get("format", "")) in formats
            and int(f.attrs.get("format_version", 0)) == FORMAT_VERSION
            and bool(f.attrs.get(COMPLETE_ATTR, False)))


def _samples(arrays: dict) -> int:
    return len(arrays["t"]) if "t" in arrays else 0


def _part_width(name: str, entries: list[dict]) -> tuple:
    for e in entries:
        if name in e["arrays"]:
            return np.shape(e["arrays"][name])[1:]
    return ()


def _column(values, count: int, width: tuple) -> np.ndarray:
    """A task's samples of one variable (NaN when the task has none of it)."""
    if values is None:
        return np.full((count, *width), math.nan)
    return np.asarray(values, dtype=float).reshape(count, *width)


def _gzip(level: int, data: np.ndarray) -> dict:
    if not data.size or not level:
        return {}
    return {"compression": "gzip", "compression_opts": level, "shuffle": True}


def _strings(f, name: str, values: list[str]) -> None:
    import h5py

    f.create_dataset(name, data=np.asarray(values, dtype=object), dtype=h5py.string_dtype())


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


__all__ = ["PART_FORMAT", "STORE_FORMAT", "combine", "read_index", "write_part"]
