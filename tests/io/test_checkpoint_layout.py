"""A checkpoint of an interrupted run opens with xarray: the restart file follows the run
file's netCDF conventions (named dimensions, coordinate labels, no phony dimensions), and
what it holds is a state of the run, checked against the spec's constraint
x1 = x2^2/2 + g sin(t) written out here; the run still resumes from it.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from cdyn.engine.io.hdf5 import open_result
from cdyn.engine.run.checkpoint import checkpoint_path
from tests.helpers import cdyn_process, kill_after_checkpoint, write_spec

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

G = 1.0
SPEC = f"""
cdyn: 1
name: ckpt_layout
coordinates: [x1, x2]
parameters: {{k1: 1, k2: -1, g: {G}}}
forces: [-k1*x1, -k2*x2]
constraints:
  holonomic: [x1 - x2**2/2 - g*sin(t)]
initial: {{q: {{x2: 0.5}}, q_dot: {{x2: 0.5}}}}
simulate: {{t_end: 40, rtol: 1e-11, atol: 1e-13}}
output: {{samples: 401}}
"""
EVERY = 4


def test_checkpoint_of_a_killed_run_opens_with_xarray(tmp_path):
    spec = write_spec(tmp_path, SPEC, "ckpt.yaml")
    out = tmp_path / "out.h5"
    common = ["--backend", "python", "--checkpoint-every", EVERY]
    kill_after_checkpoint([spec, "-o", out, *common], checkpoint_path(out), 2)
    ckpt = checkpoint_path(out)
    assert not out.exists() and ckpt.exists()

    tree = xr.open_datatree(ckpt, engine="h5netcdf")
    for node in tree.subtree:
        assert not any(str(d).startswith("phony_dim") for d in node.dataset.dims), node.path
    root = tree.dataset
    t_ckpt = float(root.attrs["t"])
    assert root.attrs["format"] == "cdyn.checkpoint" and t_ckpt >= 2 * EVERY
    assert list(root["coordinate"].values) == ["x1", "x2"]
    assert root["q"].dims == ("coordinate",) and root["q_dot"].dims == ("coordinate",)
    assert root["steps"].dims == ("step", "step_column")
    assert list(root["step_column"].values) == ["t", "h"]
    # the boundary state lies on the constraint at the checkpoint's time
    x1, x2 = root["q"].sel(coordinate="x1").item(), root["q"].sel(coordinate="x2").item()
    assert abs(x1 - x2**2 / 2 - G * np.sin(t_ckpt)) < 1e-8
    # the accepted steps (time reached, size) start at t = 0 and end at the checkpoint
    steps = root["steps"].values
    assert len(steps) > 0 and np.all(steps[:, 1] > 0)
    assert np.max(steps[:, 0]) == pytest.approx(t_ckpt, abs=1e-12)
    assert np.min(steps[:, 0] - steps[:, 1]) > -1e-12

    samples = tree["samples"].dataset
    assert samples["q"].dims == ("t", "coordinate") and samples["q_dot"].dims == ("t",
                                                                                   "coordinate")
    t = samples["t"].values
    assert np.all(np.diff(t) > 0) and t[0] == 0 and t[-1] <= t_ckpt
    np.testing.assert_allclose(t, 0.1 * np.arange(len(t)), atol=1e-12)  # the output grid
    residual = (samples["q"].sel(coordinate="x1") - samples["q"].sel(coordinate="x2") ** 2 / 2
                - G * np.sin(samples["t"]))
    assert float(np.max(np.abs(residual))) < 1e-8
    with xr.open_dataset(ckpt, engine="h5netcdf", group="samples") as plain:
        assert plain["q"].shape == (len(t), 2)
    with h5py.File(ckpt, "r") as f:  # the plain-h5py layout the resume reads is unchanged
        assert f["samples/q"].shape == (len(t), 2) and f["q"].shape == (2,)

    # the labelled checkpoint still resumes to a whole result
    res = cdyn_process("run", spec, "-o", out, *common, "--resume", "-q")
    assert res.returncode == 0, res.stderr
    with open_result(out, "cdyn.run") as f:
        assert f.attrs["status"] == "ok" and f["t"][-1] == 40
    assert not ckpt.exists()
