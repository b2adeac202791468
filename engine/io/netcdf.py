"""netCDF-4 conventions on the HDF5 files cdyn writes, through h5py alone.

A netCDF-4 file is an HDF5 file whose every dataset names its dimensions: each axis is
attached to a *dimension scale* (HDF5's ``DIMENSION_LIST``/``REFERENCE_LIST`` attributes,
h5py's ``Dataset.dims``), a 1-D dataset whose name is the dimension's name and whose
values label the axis (netCDF's coordinate variable). A reader such as
``xarray.open_dataset(path, engine="h5netcdf")`` then gives named dimensions with labels
instead of ``phony_dim_*``. The datasets keep their paths, dtypes and values: plain h5py
readers see the same file plus a few label datasets and attributes.

A dimension declared in a group is visible in its subgroups (netCDF's scoping), so the
scales live in the root group and the datasets of ``residuals``, ``invariants``,
``initial`` ... attach to them: ``xarray.open_datatree`` gives every group its labels.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.io.hdf5 import put_attr


def label_scale(group, name: str, labels, attrs: dict | None = None):
    """Create dataset ``name`` of shape (len(labels),) in ``group`` and make it the
    dimension scale ``name``: strings (variable-length UTF-8) or numbers.

    Parameters
    ----------
    group : h5py.Group
    name : str
        The dimension's (and the dataset's) name.
    labels : sequence of str or numbers
    attrs : dict, optional
        Attributes of the scale (``long_name``, ``units``).

    Returns
    -------
    h5py.Dataset
        The scale.
    """
    import h5py

    labels = list(labels)
    if labels and all(isinstance(v, str) for v in labels):
        ds = group.create_dataset(name, data=labels, dtype=h5py.string_dtype())
    else:
        ds = group.create_dataset(name, data=np.asarray(labels))
    make_scale(ds, name, attrs)
    return ds


def make_scale(ds, name: str | None = None, attrs: dict | None = None):
    """Make the existing 1-D dataset ``ds`` a dimension scale (its name by default), with
    ``attrs`` added (``long_name``, ``units``). Returns ``ds``."""
    ds.make_scale(name if name is not None else ds.name.rsplit("/", 1)[-1])
    describe(ds, attrs)
    return ds


def attach(ds, *scales) -> None:
    """Attach ``scales`` to the axes of ``ds``, in order (one per axis).

    Raises
    ------
    ValueError
        When the number of scales is not the dataset's rank or a scale's length differs
        from its axis (the file would not be valid netCDF).
    """
    if len(scales) != ds.ndim:
        raise ValueError(f"{ds.name}: {ds.ndim} axes, {len(scales)} dimension scales given")
    for axis, scale in enumerate(scales):
        if scale.shape[0] != ds.shape[axis]:
            raise ValueError(f"{ds.name}: axis {axis} has length {ds.shape[axis]}, scale "
                             f"{scale.name} {scale.shape[0]}")
        ds.dims[axis].attach_scale(scale)


def describe(ds, attrs: dict | None) -> None:
    """Set the descriptive attributes (``long_name``, ``units``, ...) of ``ds``; None
    values are skipped."""
    for key, value in (attrs or {}).items():
        if value is not None:
            put_attr(ds, key, value)
