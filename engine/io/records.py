"""Small HDF5 records: root attributes read back, attributes added to a staging file as it
is published, and tables (one dataset per column).

The batch layer keeps a task's summary row in its result file's root attributes and a
sweep's summary in a table file; it opens no HDF5 file itself (this layer alone imports
h5py). Writes go through :func:`~cdyn.engine.io.hdf5.write_atomic` or the same
fsync-then-rename steps, so a reader never sees a half-written file under a final name.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from cdyn.engine.io.hdf5 import set_attrs, write_atomic
from cdyn.engine.io.netcdf import attach, describe, make_scale
from cdyn.engine.io.publish import fsync_dir


def _text(value):
    return value.decode() if isinstance(value, bytes) else value


def read_root_attrs(path: Path, names: Iterable[str]) -> dict | None:
    """The root attributes ``names`` of an HDF5 file (those present; bytes decoded).

    Returns
    -------
    dict or None
        None when the file is missing, is not a readable HDF5 file, or an attribute
        cannot be read.
    """
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return {name: _text(f.attrs[name]) for name in names if name in f.attrs}
    except (OSError, KeyError, ValueError):  # not HDF5, truncated, an unreadable attribute
        return None


def publish_with_attrs(stage: Path, final: Path, attrs: Mapping) -> None:
    """Add ``attrs`` to the root of the staging file (ours alone), fsync it and rename it
    onto ``final``.

    The final name is never opened for writing: h5py's open-'w' truncates a file that a
    reader has open.

    Raises
    ------
    OSError
        The staging file cannot be opened, written or renamed.
    """
    import h5py

    with h5py.File(stage, "r+") as f:
        for key, value in attrs.items():
            f.attrs[key] = value
        f.flush()
    with open(stage, "rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(stage, final)
    fsync_dir(Path(final).parent)


def write_table(path: Path, attrs: Mapping, columns: Mapping[str, object],
                groups: Mapping[str, Mapping[str, np.ndarray]], row: str | None = None,
                column_attrs: Mapping[str, Mapping] | None = None) -> None:
    """Write a table atomically: root attributes, one root dataset per column, and groups
    of float columns.

    The file is a netCDF-4 table: column ``row`` (the first column when None) is the
    dimension scale of the rows, every other column (groups included) is attached to it,
    so ``xarray.open_dataset(path, engine="h5netcdf").to_dataframe()`` is the table
    indexed by that column, and ``xarray.open_datatree`` adds the groups.

    Parameters
    ----------
    attrs : mapping
        Root attributes (see :func:`~cdyn.engine.io.hdf5.set_attrs`).
    columns : mapping of str to ndarray or list of str
        Root datasets, each shape (N,); a list is stored as variable-length strings.
    groups : mapping of str to mapping of str to ndarray
        One group per key, one dataset (N,) per column, in the given order.
    column_attrs : mapping of str to mapping, optional
        Attributes of some columns (``units``, ``long_name``), by path (``name`` or
        ``group/name``); None values are skipped.

    Raises
    ------
    UsageError
        The file cannot be written.
    """
    import h5py

    strings = h5py.string_dtype()
    row = row if row is not None else next(iter(columns), None)

    def fill(f):
        set_attrs(f, dict(attrs))
        made = []
        for name, values in columns.items():
            if isinstance(values, np.ndarray):
                made.append(f.create_dataset(name, data=values))
            else:
                made.append(f.create_dataset(name, data=[str(v) for v in values],
                                             dtype=strings))
        for group, named in groups.items():
            g = f.create_group(group)
            for name, values in named.items():
                made.append(g.create_dataset(name, data=values))
        for key, described in (column_attrs or {}).items():
            if key in f:
                describe(f[key], described)
        if row is None:
            return
        scale = make_scale(f[row], row)
        for ds in made:
            if ds.name != scale.name:
                attach(ds, scale)

    write_atomic(path, fill)


def read_table(path: Path, fmt: str) -> dict | None:
    """Read a table written by :func:`write_table`.

    Returns
    -------
    dict or None
        ``attrs`` (bytes decoded), ``columns`` (root datasets, strings as object arrays of
        str) and ``groups`` (name -> column name -> array); None when the root ``format``
        attribute is not ``fmt`` (nothing else is read).

    Raises
    ------
    OSError
        The file is missing or is not a readable HDF5 file.
    """
    import h5py

    def load(ds):
        if h5py.check_string_dtype(ds.dtype) is not None:
            return np.array([_text(v) for v in ds[()]], dtype=object)
        return ds[()]

    with h5py.File(path, "r") as f:
        if _text(f.attrs.get("format", "")) != fmt:
            return None
        out = {"attrs": {k: _text(v) for k, v in f.attrs.items()}, "columns": {},
               "groups": {}}
        for name, item in f.items():
            if isinstance(item, h5py.Group):
                out["groups"][name] = {k: load(v) for k, v in item.items()
                                       if isinstance(v, h5py.Dataset)}
            else:
                out["columns"][name] = load(item)
    return out
