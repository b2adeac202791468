"""put_attr writes scalar attributes itself (h5py's general path was ~70 us each, ~130 per
result file): every value must come out with the HDF5 type, shape and value that
``obj.attrs[key] = value`` gives, so readers (h5py, xarray/h5netcdf, netCDF-C) see no
difference; other values and existing names go through h5py."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from cdyn.engine.io.hdf5 import put_attr

VALUES = {"text": "héllo wörld", "empty": "", "float": 1.5, "nan": float("nan"),
          "inf": float("-inf"), "int": 7, "int64_max": 2**63 - 1, "beyond_int64": 2**63,
          "negative": -(2**63), "true": np.bool_(True), "false": np.bool_(False),
          "np_float": np.float64(2.5), "np_int": np.int64(-3), "list": [1.0, 2.0],
          "array": np.arange(3), "strings": ["a", "b"]}


@pytest.mark.parametrize("key", sorted(VALUES))
def test_same_type_shape_and_value_as_h5py(tmp_path, key):
    value = VALUES[key]
    path = tmp_path / "a.h5"
    with h5py.File(path, "w") as f:
        f.create_group("h5py").attrs[key] = value
        put_attr(f.create_group("cdyn"), key, value)
    with h5py.File(path, "r") as f:
        ref, got = f["h5py"].attrs.get_id(key), f["cdyn"].attrs.get_id(key)
        assert ref.get_type().equal(got.get_type())
        assert ref.shape == got.shape
        a, b = f["h5py"].attrs[key], f["cdyn"].attrs[key]
        assert type(a) is type(b)
        if isinstance(a, str):
            assert a == b == value
        elif np.asarray(a).dtype.kind == "f":
            assert np.array_equal(a, b, equal_nan=True)
        else:
            assert np.array_equal(a, b)


def test_an_existing_attribute_is_replaced(tmp_path):
    with h5py.File(tmp_path / "a.h5", "w") as f:
        put_attr(f, "status", "running")
        put_attr(f, "status", "ok")
        put_attr(f, "status", 3.0)  # another type, as h5py's assignment allows
        assert f.attrs["status"] == 3.0 and list(f.attrs) == ["status"]


def test_the_names_of_twenty_thousand_coordinates_are_written(tmp_path):
    """A dataset's ``names`` attribute past 64 KB (a family of 10,000 two-coordinate
    links: 20,000 names of 16 bytes each) is written by write_atomic and read back whole
    (the earliest HDF5 format refuses it: "object header message is too large")."""
    from cdyn.engine.io.hdf5 import write_atomic, write_dataset

    names = [f"{f}{k}" for k in range(1, 10_001) for f in "xy"]
    path = tmp_path / "chain.h5"
    write_atomic(path, lambda f: write_dataset(f, "q0", np.arange(len(names)), names))
    with h5py.File(path, "r") as f:
        assert list(f["q0"].attrs["names"]) == names
        assert f["q0"][-1] == len(names) - 1
