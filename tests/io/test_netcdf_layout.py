"""Result files any program can read: the netCDF-4 conventions of cdyn's HDF5 files, read
with xarray + h5netcdf (no phony dimensions, labels, units), the plain-h5py contract kept,
and the mode of every published file following the umask.

The sign convention the layout documents (constraint_force = A^T lambda = M q_ddot - Q) is
checked against M, Q and A written out by hand for the test's system, not taken from the
engine.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import h5py
import numpy as np
import pytest

from cdyn.engine.io.hdf5 import data_digest, write_atomic, write_text_atomic
from cdyn.engine.io.permissions import current_umask
from tests.helpers import PAPER_SPECS, cli_ok, write_spec

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

M_BEAD, G = 2.0, 9.81
#: A bead of mass m on the parabola y = x^2 under gravity, with a nonholonomic constraint
#: z_dot = y x_dot (linear, homogeneous and free of t: the energy is conserved).
BEAD = f"""
cdyn: 1
name: bead_layout
coordinates: [x, y, z]
parameters: {{m: {M_BEAD}, g: {G}, p: 0.7}}
mass: [m, m, m]
forces: ["0", "-m*g", "0"]
constraints:
  holonomic: ["y - x**2"]
  nonholonomic: ["z_dot - y*x_dot"]
invariants:
  E: m*(x_dot**2 + y_dot**2 + z_dot**2)/2 + m*g*y
initial:
  q: {{x: 0.5, z: 0}}
  q_dot: {{x: p}}
simulate: {{t_end: 2, rtol: 1e-11, atol: 1e-12}}
output:
  samples: 201
  include: [q_ddot, constraint_force, multipliers]
"""
FREE = """
cdyn: 1
name: free_layout
coordinates: [u]
forces: ["-u"]
initial:
  q: {u: 1}
  q_dot: {u: 0}
simulate: {t_end: 1}
output: {samples: 11}
"""


def no_phony(ds) -> bool:
    return not any(str(d).startswith("phony_dim") for d in ds.dims)


@pytest.fixture(scope="module")
def bead(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bead")
    out = folder / "bead.h5"
    cli_ok("run", write_spec(folder, BEAD), "-o", out, "-q", "--backend", "python")
    return out


def test_root_is_a_dataset_with_named_dimensions_labels_and_units(bead):
    with xr.open_dataset(bead, engine="h5netcdf") as ds, h5py.File(bead, "r") as f:
        assert no_phony(ds)
        assert ds["q"].dims == ("t", "coordinate") and ds["q_dot"].dims == ("t", "coordinate")
        assert list(ds["coordinate"].values) == ["x", "y", "z"]
        for name in ("t", "q", "q_dot", "q_ddot", "constraint_force", "multipliers"):
            assert ds[name].attrs["units"] and ds[name].attrs["long_name"], name
        assert ds["multipliers"].dims == ("t", "constraint")
        assert list(ds["constraint"].values) == ["constraints.holonomic[0]",
                                                 "constraints.nonholonomic[0]"]
        np.testing.assert_array_equal(ds["q"].values, f["q"][()])
        np.testing.assert_array_equal(ds["t"].values, f["t"][()])
        # The labels select: the bead stays on y = x^2.
        x, y = ds["q"].sel(coordinate="x").values, ds["q"].sel(coordinate="y").values
        np.testing.assert_allclose(y, x**2, atol=1e-8)
        assert ds.attrs["format"] == "cdyn.run" and ds.attrs["status"] == "ok"
        assert bool(ds.attrs["complete"])


def test_groups_are_netcdf_groups_of_the_datatree(bead):
    dt = xr.open_datatree(bead, engine="h5netcdf")
    with h5py.File(bead, "r") as f:
        for node in dt.subtree:
            assert no_phony(node.dataset), node.path
        res = dt["residuals"]
        assert res["holonomic"].dims == ("t", "holonomic_constraint")
        assert res["holonomic_rate"].dims == ("t", "holonomic_constraint")
        assert res["nonholonomic"].dims == ("t", "nonholonomic_constraint")
        np.testing.assert_array_equal(res["holonomic"].values, f["residuals/holonomic"][()])
        np.testing.assert_array_equal(res["holonomic"]["t"].values, f["t"][()])  # inherited
        assert dt["invariants"]["E"].dims == ("t",)
        assert dt["initial"]["q0"].dims == ("coordinate",)
        assert dt["metrics"].attrs["max_abs_holonomic"] == f["metrics"].attrs[
            "max_abs_holonomic"]
        assert dt["solver"].attrs["method"] == f["solver"].attrs["method"]
    # one group alone, as plain open_dataset reads it
    with xr.open_dataset(bead, engine="h5netcdf", group="invariants") as inv:
        assert inv["E"].dims == ("t",)


def test_plain_h5py_contract_is_kept(bead):
    with h5py.File(bead, "r") as f:
        assert set(f["residuals"]) == {"holonomic", "holonomic_rate", "nonholonomic"}
        assert set(f["invariants"]) == {"E"}
        assert list(f["q"].attrs["names"]) == ["x", "y", "z"]
        assert list(f["q_dot"].attrs["names"]) == ["x_dot", "y_dot", "z_dot"]
        assert f["q"].shape == (201, 3) and f["residuals/holonomic"].shape == (201, 1)
        assert f.attrs["data_sha256"] == data_digest(f)  # string scales hashed by content
        assert bool(f.attrs["complete"])


def test_constraint_force_sign_convention(bead):
    """constraint_force = A^T lambda = M q_ddot - Q, with M = m I, Q = (0, -m g, 0) and
    A = [[-2x, 1, 0], [-y, 0, 1]] (the velocity-level rows of phi = y - x^2 and
    psi = z_dot - y x_dot) written out here."""
    with h5py.File(bead, "r") as f:
        q, q_ddot = f["q"][()], f["q_ddot"][()]
        force, lam = f["constraint_force"][()], f["multipliers"][()]
        energy = f["invariants/E"][()]
    Q = np.array([0.0, -M_BEAD * G, 0.0])
    np.testing.assert_allclose(force, M_BEAD * q_ddot - Q, rtol=1e-9, atol=1e-9)
    x, y = q[:, 0], q[:, 1]
    a_t_lam = np.stack([-2 * x * lam[:, 0] - y * lam[:, 1], lam[:, 0], lam[:, 1]], axis=1)
    np.testing.assert_allclose(force, a_t_lam, rtol=1e-9, atol=1e-9)
    # the constraint force does no work here: the energy stays put
    assert np.max(np.abs(energy - energy[0])) < 1e-8 * abs(energy[0])


def test_unconstrained_run_has_no_constraint_dimensions(tmp_path):
    out = tmp_path / "free.h5"
    cli_ok("run", write_spec(tmp_path, FREE), "-o", out, "-q", "--backend", "python")
    dt = xr.open_datatree(out, engine="h5netcdf")
    for node in dt.subtree:
        assert no_phony(node.dataset), node.path
    assert set(dt.dataset.sizes) == {"t", "coordinate"}
    np.testing.assert_allclose(dt["q"].sel(coordinate="u").values,
                               np.cos(dt["t"].values), atol=1e-5)


@pytest.mark.slow
def test_streamed_run_has_the_same_layout(tmp_path):
    """Above 100 000 samples a run is streamed through disk; its file reads the same."""
    spec = write_spec(tmp_path, BEAD.replace("samples: 201", "samples: 100001").replace(
        "include: [q_ddot, constraint_force, multipliers]", "include: []"))
    out = tmp_path / "big.h5"
    cli_ok("run", spec, "-o", out, "-q")
    dt = xr.open_datatree(out, engine="h5netcdf")
    for node in dt.subtree:
        assert no_phony(node.dataset), node.path
    assert dt["q"].dims == ("t", "coordinate") and dt["q"].shape == (100001, 3)


def test_sweep_summary_opens_as_a_table(tmp_path):
    spec = write_spec(tmp_path, BEAD.replace("samples: 201", "samples: 21"))
    folder = tmp_path / "sweep"
    cli_ok("sweep", spec, "--grid", "g=1,2,4", "-o", folder, "--workers", "1", "-q",
           "--t-end", "0.5")
    with xr.open_dataset(folder / "summary.h5", engine="h5netcdf") as ds:
        assert no_phony(ds) and ds["status"].dims == ("index",)
        table = ds.to_dataframe()
        assert list(table.index) == [0, 1, 2]
        assert list(table["status"]) == ["ok", "ok", "ok"]
    dt = xr.open_datatree(folder / "summary.h5", engine="h5netcdf")
    inputs = dt["inputs"].to_dataset().to_dataframe()
    assert list(inputs["g"]) == [1.0, 2.0, 4.0]
    assert (dt["metrics"]["max_abs_holonomic"].values < 1e-6).all()


def test_equilibria_file_opens_as_a_datatree(tmp_path):
    out = tmp_path / "eq.h5"
    cli_ok("equilibria", PAPER_SPECS / "ex08a_parabola_autonomous.yaml", "-o", out)
    dt = xr.open_datatree(out, engine="h5netcdf")
    assert dt.attrs["format"] == "cdyn.equilibria" and bool(dt.attrs["complete"])
    sets = dt["sets"]
    assert len(sets.children) >= 1
    assert all("verdict" in child.attrs for child in sets.children.values())


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_published_files_follow_the_umask(tmp_path, umask, mode):
    from cdyn.engine.figures._common import new_figure
    from cdyn.engine.figures.output import save_figure

    old = os.umask(umask)
    try:
        assert current_umask() == umask
        write_atomic(tmp_path / "a.h5", lambda f: f.create_dataset("x", data=[1.0]))
        write_text_atomic(tmp_path / "a.txt", "text\n")
        fig = new_figure()
        fig.add_subplot().plot([0, 1])
        save_figure(fig, tmp_path / "a.png", "test", {"title": "t"})
        cli_ok("run", write_spec(tmp_path, FREE), "-o", tmp_path / "r.h5", "-q",
               "--backend", "python")
    finally:
        os.umask(old)
    for name in ("a.h5", "a.txt", "a.png", "r.h5"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode, name


def test_workprecision_file_opens_as_a_datatree_with_named_dimensions(tmp_path):
    """The work-precision table's columns share the root dimension `row` and the
    reference's values `reference_component` (their names): no phony dimensions."""
    out = tmp_path / "wp.h5"
    spec = PAPER_SPECS.parent / "workprecision" / "ex04a_closed_form.yaml"
    cli_ok("workprecision", str(spec), "--methods", "DOP853,RK45", "--formulations",
           "standard", "--tolerances", "1e-5,1e-8", "--repeat", "1", "-o", str(out))
    tree = xr.open_datatree(out, engine="h5netcdf")
    for node in tree.subtree:
        assert no_phony(node.dataset), node.path
    rows = tree["rows"].dataset
    assert rows.sizes["row"] == 4
    assert [str(m) for m in rows["method"].values] == ["DOP853", "DOP853", "RK45", "RK45"]
    values = tree["reference"].dataset["values"]
    assert values.dims == ("reference_component",)
    with h5py.File(out, "r") as f:  # the plain-h5py layout is unchanged
        assert f.attrs["format"] == "cdyn.workprecision"
        assert f["rows/method"].shape == (4,)
