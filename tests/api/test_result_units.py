"""`Result.units` and `to_xarray()`'s attributes carry the spec's `units` section: the same
dict from an in-memory run and from its file, velocities in coordinate unit / time unit,
the run file's `units` attributes on the xarray variables; without a `units` section the
dict is empty and the attributes keep the bracket notation. The expected texts are
written out here.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

import cdyn

BASE = textwrap.dedent("""\
    name: bead_units
    coordinates: [x, y]
    parameters: {k: 4, x0: 0.5}
    forces: ["-k*x", "-k*y"]
    constraints:
      holonomic: ["y - x"]
    initial:
      q: {x: x0, y: x0}
      q_dot: {x: 0, y: 0}
    simulate: {t_end: 0.5}
    output: {samples: 11, include: [q_ddot, constraint_force]}
""")
UNITS = "units: {t: s, x: m, y: m, k: 1/s^2}\n"
EXPECTED = {"t": "s", "x": "m", "y": "m", "k": "1/s^2"}


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "bead.yaml"
    path.write_text(BASE + UNITS)
    return path


def test_units_of_an_in_memory_run_and_of_its_file_agree(spec, tmp_path):
    out = tmp_path / "bead.h5"
    memory = cdyn.run(spec)
    cdyn.run(spec, output=out)
    on_file = cdyn.open_result(out)
    assert memory.units == EXPECTED and on_file.units == EXPECTED
    for r in (memory, on_file):
        assert r.unit("t") == "s" and r.unit("x") == "m" and r.unit("x_dot") == "m/s"
        assert r.unit("k") == "1/s^2" and r.unit("x0") is None


def test_to_xarray_has_the_units_attributes_of_the_run_file(spec):
    pytest.importorskip("xarray")
    ds = cdyn.run(spec).to_xarray()
    assert ds["t"].attrs["units"] == "s"
    assert ds["q"].attrs["units"] == "m" and ds["q_dot"].attrs["units"] == "m/s"
    assert ds["q_ddot"].attrs["units"] == "m/s^2"
    assert ds["constraint_force"].attrs["units"] == "[Q]"  # not derivable, see the docs
    assert list(ds["coordinate_units"].values) == ["m", "m"]
    assert json.loads(ds.attrs["parameter_units"]) == {"k": "1/s^2"}
    assert ds["q"].attrs["long_name"] == "generalized coordinates q"


def test_to_xarray_attributes_match_the_file_read_by_xarray(spec, tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    out = tmp_path / "bead.h5"
    ds = cdyn.run(spec, output=out).to_xarray()
    with xr.open_dataset(out, engine="h5netcdf") as f:
        for name in ("t", "q", "q_dot", "q_ddot", "constraint_force"):
            assert ds[name].attrs["units"] == f[name].attrs["units"], name


def test_without_a_units_section_there_are_no_units(tmp_path):
    path = tmp_path / "plain.yaml"
    path.write_text(BASE)
    r = cdyn.run(path)
    assert r.units == {} and r.unit("x") is None and r.unit("x_dot") is None
    try:
        import xarray  # noqa: F401
    except ImportError:
        return
    ds = r.to_xarray()
    assert ds["q"].attrs["units"] == "[q]" and ds["t"].attrs["units"] == "[t]"
    assert "coordinate_units" not in ds.coords and "parameter_units" not in ds.attrs
