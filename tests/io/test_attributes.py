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
