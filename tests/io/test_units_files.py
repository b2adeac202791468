"""The spec's `units` in the other result files: the equilibria document (JSON and HDF5)
names the units of t, the coordinates of its points and the parameters of its regions; a
sweep summary's input columns carry their units as netCDF `units` attributes (a parameter's
as written, an initial velocity's as coordinate unit / time unit) and the table as
`input_units`. Without a `units` section neither file changes. Expected texts are written
out here.
"""

from __future__ import annotations

import json

import h5py
import pytest

from tests.helpers import cli_ok, write_spec

#: A 1-D double well x'' = a x - x^3: equilibria at x = 0 and x = +-sqrt(a).
WELL = """
cdyn: 1
name: well_units
coordinates: [x]
parameters: {a: 1}
potential: -a*x**2/2 + x**4/4
initial: {q: {x: 0.5}, q_dot: {x: 0}}
simulate: {t_end: 0.5}
output: {samples: 11}
equilibria:
  bounds: {x: [-3, 3]}
"""
UNITS = "units: {t: s, x: m, a: 1/s^2}\n"


def test_equilibria_documents_name_the_units(tmp_path):
    spec = write_spec(tmp_path, WELL + UNITS)
    cli_ok("equilibria", spec, "-o", tmp_path / "eq.json")
    cli_ok("equilibria", spec, "-o", tmp_path / "eq.h5")
    doc = json.loads((tmp_path / "eq.json").read_text())
    assert doc["units"] == {"t": "s", "x": "m", "a": "1/s^2"}
    points = sorted(s["point"]["x"] for s in doc["sets"])
    assert points == pytest.approx([-1, 0, 1], abs=1e-9)  # +-sqrt(a), 0
    with h5py.File(tmp_path / "eq.h5", "r") as f:
        assert json.loads(f.attrs["units"]) == doc["units"]
        assert json.loads(f.attrs["document"])["units"] == doc["units"]


def test_equilibria_document_without_units_has_no_units_key(tmp_path):
    spec = write_spec(tmp_path, WELL)
    cli_ok("equilibria", spec, "-o", tmp_path / "eq.json")
    cli_ok("equilibria", spec, "-o", tmp_path / "eq.h5")
    assert "units" not in json.loads((tmp_path / "eq.json").read_text())
    with h5py.File(tmp_path / "eq.h5", "r") as f:
        assert "units" not in f.attrs


def test_sweep_summary_columns_carry_the_units(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    spec = write_spec(tmp_path, WELL + UNITS)
    folder = tmp_path / "sweep"
    cli_ok("sweep", spec, "--grid", "a=1,2", "--initial", "q_dot.x=0,0.1", "-o", folder,
           "--workers", "1", "-q")
    tree = xr.open_datatree(folder / "summary.h5", engine="h5netcdf")
    inputs = tree["inputs"].dataset
    assert inputs["a"].attrs["units"] == "1/s^2"
    assert inputs["q_dot.x"].attrs["units"] == "m/s"
    assert json.loads(tree.attrs["input_units"]) == {"a": "1/s^2", "q_dot.x": "m/s"}
    assert sorted(inputs["a"].values) == [1.0, 1.0, 2.0, 2.0]


def test_sweep_summary_without_units_has_no_unit_attributes(tmp_path):
    spec = write_spec(tmp_path, WELL)
    folder = tmp_path / "sweep"
    cli_ok("sweep", spec, "--grid", "a=1,2", "-o", folder, "--workers", "1", "-q")
    with h5py.File(folder / "summary.h5", "r") as f:
        assert "units" not in f["inputs/a"].attrs and "input_units" not in f.attrs
