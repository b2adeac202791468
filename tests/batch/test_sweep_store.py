"""Sweeps that keep their trajectories in one store (`cdyn sweep --store`).

Expectations come from outside the store code: each stored trajectory is compared with a
direct `cdyn.run` of the same parameters, and with the constraint of Example 1 itself
(x1 = x2**2/2 + g sin t, g = 1) evaluated here on the stored q; the file is read with
h5py (and with xarray where it is installed); the padding of the combined layout is checked
against trajectories written here.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import cdyn
from cdyn.cli.main import app
from cdyn.engine.batch.store import PARTS_DIR, STORE_NAME, part_paths
from cdyn.engine.errors import UsageError
from cdyn.engine.io.publish import TMP_PREFIX
from cdyn.engine.io.sweep_store import combine, read_index, write_part
from tests.helpers import ROOT, write_spec

EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
#: Example 1 over a 3 x 2 (k1, k2) grid, t_end 2 (41 samples of output.every 0.05).
GRID = {"k1": [0.5, 1.0, 1.5], "k2": [-1.5, -0.5]}
T_END = 2.0

# x1'' = k x1^3 on the line x1 = x2 from x = 1 at rest: k = -1 oscillates to t_end 5, k = 1
# blows up at t* = 1.854 / sqrt(2 k) ... before t_end (the run fails with fewer samples).
CUBIC = """\
    cdyn: 1
    name: cubic_pair
    coordinates: [x1, x2]
    parameters:
      k: -1
    forces: ["k*x1**3", "k*x2**3"]
    constraints:
      holonomic: ["x1 - x2"]
    initial:
      q: {x1: 1, x2: 1}
    simulate:
      t_end: 5
      rtol: 1e-9
      atol: 1e-12
    output:
      samples: 51
    """


def _store(folder) -> dict:
    """The store read with h5py: every dataset, strings decoded."""
    out = {}
    with h5py.File(folder / STORE_NAME, "r") as f:
        assert f.attrs["format"] == "cdyn.sweep-store" and bool(f.attrs["complete"])
        for name, ds in f.items():
            value = ds[()]
            if value.dtype == object:
                value = np.array([v.decode() if isinstance(v, bytes) else v for v in value])
            out[name] = value
    return out


@pytest.fixture(scope="module")
def ex01_store(tmp_path_factory):
    """Example 1 swept with --store on 2 local workers: (folder, outcome)."""
    folder = tmp_path_factory.mktemp("store") / "sweep"
    result = cdyn.sweep(EX01, grid=GRID, t_end=T_END, output=folder, workers=2, store=True)
    return folder, result


def test_store_holds_what_direct_runs_give(ex01_store):
    folder, result = ex01_store
    assert result.exit_code == 0 and result.counts["ok"] == 6
    assert not any(folder.glob("task-*.h5"))  # no file per task
    s = _store(folder)
    assert s["task"].tolist() == list(range(6))
    assert s["k1"].tolist() == [0.5, 0.5, 1.0, 1.0, 1.5, 1.5]
    assert s["k2"].tolist() == [-1.5, -0.5] * 3
    assert s["status"].tolist() == ["ok"] * 6
    assert s["t"].shape == (41,) and s["n_samples"].tolist() == [41] * 6
    assert s["q"].shape == (6, 41, 2) and s["q_dot"].shape == (6, 41, 2)
    for i in (0, 3, 5):
        direct = cdyn.run(EX01, t_end=T_END, overrides={"k1": float(s["k1"][i]),
                                                        "k2": float(s["k2"][i])})
        np.testing.assert_allclose(s["t"], direct.t, rtol=0, atol=1e-14)
        np.testing.assert_allclose(s["q"][i], direct.q, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(s["q_dot"][i], direct.q_dot, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(s["residual_holonomic"][i, :, 0],
                                   direct.residuals["holonomic"][:, 0], rtol=0, atol=1e-15)
    # the moving parabola itself, on every stored sample (rtol 2.5e-13 of the spec)
    phi = s["q"][..., 0] - s["q"][..., 1] ** 2 / 2 - np.sin(s["t"])[None, :]
    assert np.max(np.abs(phi)) < 1e-9
    assert s["input_hash"].tolist() == [r["input_hash"] for r in result.rows]
    summary = result.summary()
    assert list(summary["file"]) == [STORE_NAME] * 6


def test_store_opens_as_one_xarray_dataset(ex01_store):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    folder, _ = ex01_store
    ds = cdyn.open_sweep(folder)
    assert isinstance(ds, xr.Dataset)
    assert {"k1", "k2", "task", "t", "coordinate"} <= set(ds.coords)
    assert ds.q.dims == ("task", "t", "coordinate")
    assert ds.coordinate.values.tolist() == ["x1", "x2"]
    direct = cdyn.run(EX01, t_end=T_END, overrides={"k1": 1.5, "k2": -0.5})
    picked = ds.q.where((ds.k1 == 1.5) & (ds.k2 == -0.5), drop=True)
    np.testing.assert_allclose(picked.values[0], direct.q, rtol=1e-12, atol=1e-14)
    ds.close()


def test_open_sweep_without_xarray_says_what_to_install(ex01_store, monkeypatch):
    folder, _ = ex01_store
    monkeypatch.setitem(sys.modules, "xarray", None)  # import xarray raises ImportError
    with pytest.raises(UsageError, match=r"pip install 'cdyn\[xarray\]'"):
        cdyn.open_sweep(folder)


def test_open_sweep_refuses_a_folder_without_store(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        cdyn.open_sweep(tmp_path)


def test_resume_redoes_only_the_tasks_of_a_lost_or_torn_part(ex01_store, tmp_path):
    """A part lost with its worker, and one cut short on disk: a re-run computes exactly
    their tasks, reads the other parts' rows, and the store again holds all six."""
    import shutil

    source, _ = ex01_store
    folder = tmp_path / "sweep"
    shutil.copytree(source, folder)
    parts = part_paths(folder)
    assert len(parts) >= 2
    lost = {h for h, _ in read_index(parts[0])}
    torn = {h for h, _ in read_index(parts[-1])}
    parts[0].unlink()
    data = parts[-1].read_bytes()
    parts[-1].write_bytes(data[:len(data) // 2])  # a torn file under a part's name
    # the temporary of a writer killed mid-write (pid 2**22 + 1 is past any pid_max default)
    stray = folder / PARTS_DIR / f"{TMP_PREFIX}part-x.h5.{2**22 + 1}.abc.h5"
    stray.write_bytes(data[:100])
    (folder / STORE_NAME).unlink()
    result = CliRunner().invoke(app, ["sweep", str(EX01), "--grid", "k1=0.5,1.0,1.5",
                                      "--grid", "k2=-1.5,-0.5", "--t-end", "2", "-o",
                                      str(folder), "--workers", "1", "--store", "--quiet"])
    assert result.exit_code == 0, result.output
    assert f"{len(lost | torn)} executed" in result.output
    assert f"store        {folder / STORE_NAME} (6 of 6 tasks)" in result.output
    assert not stray.exists()
    with h5py.File(folder / "summary.h5", "r") as f:
        resumed = f["resumed"][()]
    s = _store(folder)
    assert {h for h, r in zip(s["input_hash"], resumed, strict=True) if not r} == lost | torn
    np.testing.assert_array_equal(s["q"], _store(source)["q"])


def test_force_recomputes_every_task_into_new_parts(ex01_store, tmp_path):
    import shutil

    source, _ = ex01_store
    folder = tmp_path / "sweep"
    shutil.copytree(source, folder)
    old = set(part_paths(folder))
    result = cdyn.sweep(EX01, grid=GRID, t_end=T_END, output=folder, workers=1, store=True,
                        force=True)
    assert result.outcome.executed == 6 and not result.counts.get("resumed")
    assert not old & set(part_paths(folder))
    np.testing.assert_array_equal(_store(folder)["q"], _store(source)["q"])


def test_a_failed_task_keeps_its_shorter_trajectory_nan_padded(tmp_path):
    spec = write_spec(tmp_path, CUBIC)
    folder = tmp_path / "sweep"
    result = cdyn.sweep(spec, grid={"k": [-1.0, 1.0]}, output=folder, workers=1, store=True)
    assert result.exit_code == 3  # the blow-up fails
    s = _store(folder)
    assert s["status"].tolist() == ["ok", "failed"]
    assert s["n_samples"][0] == 51 and 0 < s["n_samples"][1] < 51
    n = s["n_samples"][1]
    assert np.isnan(s["q"][1, n:]).all() and np.isfinite(s["q"][1, :n]).all()
    direct = cdyn.run(spec, overrides={"k": 1.0})
    np.testing.assert_allclose(s["q"][1, :n], direct.q, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(s["t"][:n], direct.t, rtol=0, atol=0)


def test_combine_pads_and_keeps_per_task_times_when_grids_differ(tmp_path):
    """Two tasks on different output grids: (task, sample) with t(task, sample)."""
    layout = {"variables": {"t": {"dims": ["t"]},
                            "q": {"dims": ["t", "coordinate"], "units": "[q]"}},
              "labels": {"coordinate": ["x"]}}
    t_a, t_b = np.linspace(0, 1, 4)[:3], np.linspace(0, 2, 5)  # t_a: no prefix of t_b
    entries = [{"input_hash": "a", "row": {"status": "ok"},
                "arrays": {"t": t_a, "q": t_a[:, None] ** 2}},
               {"input_hash": "b", "row": {"status": "ok"},
                "arrays": {"t": t_b, "q": -t_b[:, None]}},
               {"input_hash": "c", "row": {"status": "failed"}, "arrays": {}}]
    parts = tmp_path / "parts"
    parts.mkdir()
    write_part(parts / "part-1.h5", entries[:2], layout)
    write_part(parts / "part-2.h5", entries[2:], layout)
    count = combine(tmp_path / "store.h5", [parts / "part-1.h5", parts / "part-2.h5"],
                    ["c", "b", "a", "missing"], {"task": [7, 8, 9, 10], "k": [1, 2, 3, 4]},
                    {"n_tasks": 4})
    assert count == 3
    with h5py.File(tmp_path / "store.h5", "r") as f:
        assert f.attrs["time_layout"] == "per-task t(task, sample)"
        assert f["task"][()].tolist() == [7, 8, 9]
        assert f["k"][()].tolist() == [1.0, 2.0, 3.0]
        assert f["n_samples"][()].tolist() == [0, 5, 3]
        t, q = f["t"][()], f["q"][()]
    assert t.shape == (3, 5) and q.shape == (3, 5, 1)
    assert np.isnan(t[0]).all() and np.isnan(q[0]).all()
    np.testing.assert_array_equal(t[1], t_b)
    np.testing.assert_array_equal(q[1, :, 0], -t_b)
    np.testing.assert_array_equal(t[2, :3], t_a)
    np.testing.assert_array_equal(q[2, :3, 0], t_a ** 2)
    assert np.isnan(t[2, 3:]).all() and np.isnan(q[2, 3:]).all()


def test_store_is_refused_with_summary_only_and_for_equilibria(tmp_path):
    with pytest.raises(UsageError, match="exclude each other"):
        cdyn.sweep(EX01, grid={"k1": [1.0]}, t_end=1.0, output=tmp_path / "a", workers=1,
                   store=True, summary_only=True)
    with pytest.raises(UsageError, match="equilibria tasks have none"):
        cdyn.sweep(EX01, grid={"k1": [1.0]}, output=tmp_path / "b", workers=1, store=True,
                   task="equilibria")


@pytest.mark.slow
def test_store_on_a_dask_local_cluster_equals_the_local_pool(ex01_store, tmp_path):
    pytest.importorskip("distributed")
    source, _ = ex01_store
    folder = tmp_path / "dask"
    result = cdyn.sweep(EX01, grid=GRID, t_end=T_END, output=folder, workers=2,
                        scheduler="local", store=True)
    assert result.exit_code == 0 and result.counts["ok"] == 6
    a, b = _store(folder), _store(source)
    for name in ("task", "k1", "k2", "t", "n_samples", "q", "q_dot", "status"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


KILL_SCRIPT = """
import sys
import cdyn
if __name__ == "__main__":
    out = cdyn.sweep(sys.argv[1], grid={"k1": [0.5, 0.75, 1.0, 1.25, 1.5], "k2": [-1.0]},
                     t_end=2.0, output=sys.argv[2], workers=1, store=True)
    print("EXIT", out.exit_code, out.outcome.lost)
"""


@pytest.mark.slow
def test_a_worker_killed_while_writing_its_part_loses_only_that_chunk(tmp_path):
    """kill -9 of the worker inside its part's write (held there by the write-delay test
    hook): the chunk's temporary is removed, its tasks are lost (not half-read), and a
    re-run computes exactly them."""
    script = tmp_path / "kill.py"
    script.write_text(KILL_SCRIPT)
    folder = tmp_path / "sweep"
    env = dict(os.environ, CDYN_FAULT_WRITE_DELAY="3")
    proc = subprocess.Popen([sys.executable, str(script), str(EX01), str(folder)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    victim = None
    while victim is None and time.monotonic() < deadline:
        for path in (folder / PARTS_DIR).glob(f"{TMP_PREFIX}part-*"):
            victim = int(path.name.split(".h5.", 1)[1].split(".", 1)[0])
            break
        time.sleep(0.05)
    assert victim is not None, "no part was being written"
    os.kill(victim, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    code, lost = stdout.split("EXIT", 1)[1].split()
    assert int(code) == 3 and int(lost) >= 1
    assert not list((folder / PARTS_DIR).glob(f"{TMP_PREFIX}*"))
    stored = {h for p in part_paths(folder) for h, _ in read_index(p)}
    assert len(stored) == 5 - int(lost)
    again = subprocess.run([sys.executable, str(script), str(EX01), str(folder)],
                           capture_output=True, text=True, timeout=300)
    assert again.stdout.split("EXIT", 1)[1].split() == ["0", "0"], again.stdout + again.stderr
    s = _store(folder)
    assert s["status"].tolist() == ["ok"] * 5
    assert len(set(s["input_hash"]) - stored) == int(lost)
