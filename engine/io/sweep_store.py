"""A sweep's trajectory store: the parts workers publish and the one file they are combined
into (formats ``cdyn.sweep-store-part`` and ``cdyn.sweep-store``).

A **part** holds the trajectories of one chunk of tasks, as one worker computed them: per
task its input hash, its summary row (JSON) and its sample count, and per variable (``t``,
``q``, ``q_dot``, the residuals, ...) the tasks' samples one after the other along axis 0,
chunked and compressed. It is written as every cdyn file is (a temporary, fsynced,
renamed, the folder fsynced; :func:`~cdyn.engine.io.hdf5.write_atomic`): one fsync per
chunk of tasks, and a part is whole or absent. Appending chunk after chunk to one HDF5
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
FORMAT_VERSION = 1
#: gzip level of the parts (written by the workers, between two tasks: cheap) and of the
#: store (written once); gzip rather than lzf so that netCDF-C readers open the store too.
PART_GZIP = 1
STORE_GZIP = 4
#: Bytes of one compressed chunk of a store variable (about: whole tasks per chunk).
STORE_CHUNK_BYTES = 1 << 20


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
        for name in names:
            width = _width(name, entries)
            blocks = [_column(e["arrays"].get(name), count, width)
                      for e, count in zip(entries, counts, strict=True)]
            data = np.concatenate(blocks) if blocks else np.empty((0, *width))
            f.create_dataset(name, data=data, chunks=data.shape[0] > 0 or None,
                             **_gzip(PART_GZIP, data))

    write_atomic(path, fill)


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

    Every variable is assembled in memory (one at a time: tasks x samples x width), then
    written chunked by whole tasks and compressed.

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
    for k, source in enumerate(sources):
        try:
            with h5py.File(source, "r") as f:
                if not _whole(f, (PART_FORMAT,)):
                    continue  # a torn or foreign file: its tasks are computed again
                hashes = [_text(v) for v in f["input_hash"][()]]
                part_layout = json.loads(_text(f.attrs["layout"]))
        except (OSError, KeyError, ValueError, TypeError):
            continue
        layout["variables"].update(part_layout["variables"])
        layout["labels"].update(part_layout["labels"])
        for position, digest in enumerate(hashes):
            where[digest] = (k, position)
    kept = [i for i, digest in enumerate(order) if digest in where]
    slot = {order[i]: j for j, i in enumerate(kept)}
    index = {name: np.full(len(kept), "", dtype=object) for name in ("input_hash", "row")}
    n_samples = np.zeros(len(kept), dtype=np.int64)
    t_rows: list = [None] * len(kept)
    by_source: dict[int, list[tuple[int, int]]] = {}
    for digest, j in slot.items():
        k, position = where[digest]
        by_source.setdefault(k, []).append((position, j))
    offsets = {}
    for k, picks in by_source.items():
        with h5py.File(sources[k], "r") as f:
            counts = f["n_samples"][()]
            starts = np.concatenate([[0], np.cumsum(counts)])
            offsets[k] = starts
            t_all = f["t"][()] if "t" in f else np.empty(0)
            rows, hashes = f["row"][()], f["input_hash"][()]
            for position, j in picks:
                n_samples[j] = counts[position]
                t_rows[j] = t_all[starts[position]:starts[position + 1]]
                index["row"][j] = _text(rows[position])
                index["input_hash"][j] = _text(hashes[position])
    longest = max(range(len(kept)), key=lambda j: n_samples[j], default=None)
    n_max = int(n_samples[longest]) if longest is not None else 0
    grid = t_rows[longest] if longest is not None else np.empty(0)
    shared = all(np.array_equal(t, grid[:len(t)]) for t in t_rows)
    time_dim = "t" if shared else "sample"

    def fill(f):
        for key, value in {"format": STORE_FORMAT, "format_version": FORMAT_VERSION,
                           "time_layout": "common grid t" if shared else
                           "per-task t(task, sample)", **attrs}.items():
            put_attr(f, key, value)
        f.create_dataset("task", data=np.asarray([coords["task"][i] for i in kept],
                                                 dtype=np.int64))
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
        _strings(f, "input_hash", list(index["input_hash"]))
        f.create_dataset("n_samples", data=n_samples)
        status = [json.loads(r).get("status", "") for r in index["row"]]
        _strings(f, "status", status)
        coordinates = " ".join(swept)  # CF: the swept inputs are coordinates on task
        for name, what in (("input_hash", "input hash of the task"),
                           ("n_samples", "samples of the task's trajectory (the rest NaN)"),
                           ("status", "how the task ended (ok, failed)")):
            attach(f[name], task)
            describe(f[name], {"long_name": what, "coordinates": coordinates or None})
        if not shared:
            _store_variable(f, "t", {"dims": ["t"], "long_name": "time", "units": "[t]"},
                            sources, by_source, offsets, n_samples, n_max, scales,
                            time_dim, coordinates)
        for name, spec in layout["variables"].items():
            if name == "t":
                continue
            _store_variable(f, name, spec, sources, by_source, offsets, n_samples, n_max,
                            scales, time_dim, coordinates)

    write_atomic(path, fill)
    return len(kept)


def _store_variable(f, name, spec, sources, by_source, offsets, n_samples, n_max, scales,
                    time_dim, coordinates) -> None:
    """One variable of the store: (task, time, ...) NaN-padded, from the sources."""
    import h5py

    extra = [d for d in spec["dims"][1:]]
    width = tuple(len(scales[d]) for d in extra)
    data = np.full((len(n_samples), n_max, *width), math.nan)
    for k, picks in by_source.items():
        with h5py.File(sources[k], "r") as src:
            if name not in src:
                continue
            block = src[name][()]
            starts = offsets[k]
            for position, j in picks:
                data[j, :n_samples[j]] = block[starts[position]:starts[position + 1]]
    per_task = max(1, STORE_CHUNK_BYTES // max(1, data[0].nbytes if len(data) else 1))
    chunks = (min(len(data), per_task), *data.shape[1:]) if data.size else None
    f.create_dataset(name, data=data, chunks=chunks, **_gzip(STORE_GZIP, data))
    attach(f[name], scales["task"], scales[time_dim], *(scales[d] for d in extra))
    describe(f[name], {"long_name": spec.get("long_name"), "units": spec.get("units"),
                       "coordinates": coordinates or None})


def _whole(f, formats: tuple) -> bool:
    """Whether ``f`` is a whole file of one of ``formats`` (this version, complete)."""
    return (_text(f.attrs.get("format", "")) in formats
            and int(f.attrs.get("format_version", 0)) == FORMAT_VERSION
            and bool(f.attrs.get(COMPLETE_ATTR, False)))


def _samples(arrays: dict) -> int:
    return len(arrays["t"]) if "t" in arrays else 0


def _width(name: str, entries: list[dict]) -> tuple:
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
    if not data.size:
        return {}
    return {"compression": "gzip", "compression_opts": level, "shuffle": True}


def _strings(f, name: str, values: list[str]) -> None:
    import h5py

    f.create_dataset(name, data=np.asarray(values, dtype=object), dtype=h5py.string_dtype())


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


__all__ = ["PART_FORMAT", "STORE_FORMAT", "combine", "read_index", "write_part"]
