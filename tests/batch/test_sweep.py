"""`cdyn sweep` / `cdyn batch`: grids and samples, executors, failures, resume, signals.

Expectations are computed independently of the sweep code: each task's result is compared
with a direct run of the same spec with the same ``--set`` values (engine ``load_spec`` +
``run``, or ``cdyn equilibria``), random draws with numpy's Generator called here, and the
stability verdicts of the damped pair with the hand derivation below.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.batch.driver import run_sweep
from cdyn.engine.batch.executors import Executor, LocalPoolExecutor, make_executor
from cdyn.engine.batch.plan import make_plan
from cdyn.engine.batch.report import status_table
from cdyn.engine.batch.rows import read_result_row
from cdyn.engine.batch.tasks import make_tasks
from cdyn.engine.batch.worker import worker_init
from cdyn.engine.errors import SpecError, UsageError
from cdyn.engine.interrupts import Interrupted
from cdyn.engine.run.request import RunRequest
from cdyn.engine.run.simulate import run as run_spec
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import CDYN, ROOT, cdyn_process, read_result, write_spec

EX08A = ROOT / "specs" / "paper" / "ex08a_parabola_autonomous.yaml"

# x1'' = k x1^3, x2'' = k x2^3 on the line x1 = x2 (M = I): with x(0) = 1, x_dot(0) = v the
# motion stays on the line, x'' = k x^3. For k < 0 it oscillates; for k > 0 it blows up in
# finite time (x' ^2 / 2 = k (x^4 - 1) / 4 for v = 0: t* = int_1^inf dx / sqrt(k (x^4-1)/2)
# = 1.854 / sqrt(k)), before t_end = 5: the run fails (exit 3).
CUBIC = """\
    cdyn: 1
    name: cubic_pair
    coordinates: [x1, x2]
    parameters:
      k: -1
      v: 0
    forces: ["k*x1**3", "k*x2**3"]
    constraints:
      holonomic: ["x1 - x2"]
    initial:
      q: {x1: 1, x2: 1}
      q_dot: {x1: v, x2: v}
    simulate:
      t_end: 5
      rtol: 1e-9
      atol: 1e-12
    output:
      samples: 51
    """

# The same on the Python backend with a longer horizon: ~0.1-0.5 s a task, so a signal
# arrives while tasks run.
SLOW = CUBIC.replace("t_end: 5", "t_end: 20\n      backend: python").replace(
    "name: cubic_pair", "name: slow_pair")

# Damped pair on the line x1 = x2: Q = (-k x1 - c x1_dot, -k x2 - c x2_dot), M = I.
# Eq. (5) gives x'' = -k x - c x_dot along the line; the equilibrium is the origin with
# det[lam^2 M - lam dF/dq_dot - dF/dq] restricted to the line ~ lam^2 + c lam + k. For
# k < 0 a root is positive: conditionally unstable. For k > 0, c > 0 both roots have
# negative real parts and u = 0: conditionally asymptotically stable.
DAMPED = """\
    cdyn: 1
    name: damped_pair
    coordinates: [x1, x2]
    parameters:
      k: 1
      c: 1
    forces: ["-k*x1 - c*x1_dot", "-k*x2 - c*x2_dot"]
    constraints:
      holonomic: ["x1 - x2"]
    initial:
      q: {x1: 1}
    simulate:
      t_end: 1
    equilibria:
      bounds: {x1: [-2, 2], x2: [-2, 2]}
    """


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """One compiled-model cache for the module (compiled once, reused by every sweep)."""
    return tmp_path_factory.mktemp("cdyn-cache")


@pytest.fixture
def env(cache, monkeypatch) -> dict:
    monkeypatch.setenv("CDYN_CACHE_DIR", str(cache))
    return {**os.environ, "CDYN_CACHE_DIR": str(cache)}


def cdyn(env: dict, *args, timeout: float = 120) -> subprocess.CompletedProcess:
    """`cdyn ARGS...` as a process with the module's cache, bounded to ``timeout`` s."""
    return cdyn_process(*args, env=env, timeout=timeout)


def summary(folder: Path) -> dict:
    """summary.h5 read with h5py (not with the sweep module)."""
    with h5py.File(folder / "summary.h5", "r") as f:
        out = {"attrs": dict(f.attrs), "index": f["index"][()].tolist()}
        for key in ("file", "status", "message"):
            out[key] = [v.decode() for v in f[key][()]]
        for group in ("inputs", "metrics", "cost", "verdicts"):
            out[group] = {k: f[group][k][()] for k in f[group]}
    return out


def direct_run(spec_path: Path, sets: dict, out: Path, t_end: float | None = None) -> dict:
    """What `cdyn run SPEC --set k=v ... [--t-end T] -o OUT` computes (engine call, no
    sweep code)."""
    run_spec(load_spec(spec_path, sets), out, RunRequest(t_end=t_end), progress=False)
    return read_result(out)


def pool(workers: int) -> LocalPoolExecutor:
    """The local pool as `cdyn sweep` makes it: with the sweep's worker initialiser."""
    return LocalPoolExecutor(workers, initializer=worker_init)


def task_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("task-*.h5"))


def kill_a_worker_after_the_first_result(executor, out: Path) -> list[int]:
    """SIGKILL one pool process (as the OOM killer would) once the first task file is in
    ``out``, from a background thread; returns the list the killed pid is appended to."""
    import threading

    killed: list[int] = []

    def kill_one():
        deadline = time.monotonic() + 60
        while len(task_files(out)) < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        processes = list(executor._pool._processes.values()) if executor._pool else []
        if processes:
            os.kill(processes[0].pid, signal.SIGKILL)
            killed.append(processes[0].pid)

    threading.Thread(target=kill_one, daemon=True).start()
    return killed


# --------------------------------------------------------------------------------------
# syntax: one-line errors, exit 2
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("flag, value, words", [
    ("--grid", "k=1:2", "START:STOP:NUM"),
    ("--grid", "k=a:b:3", "START:STOP:NUM"),
    ("--grid", "k=0:1:0", "NUM must be"),
    ("--grid", "k", "expected NAME=VALUES"),
    ("--grid", "kk=0:1:3", "no parameter named 'kk' (did you mean 'k'?)"),
    ("--grid", "k=__import__('os').system('true')", "START:STOP:NUM"),
    ("--random", "k=gauss(0,1)", "unknown distribution 'gauss'"),
    ("--random", "k=normal(0,-1)", "sigma > 0"),
    ("--random", "k=uniform(1)", "uniform(a,b)"),
    ("--random", "k=loguniform(0,1)", "a > 0"),
    ("--initial", "x1=+normal(0,1)", "q.COORDINATE"),
    ("--initial", "q.x9=0:1:2", "no coordinate 'x9'"),
])
def test_bad_sweep_syntax_is_one_line_exit_2(tmp_path, env, flag, value, words):
    spec = write_spec(tmp_path, CUBIC, "cubic.yaml")
    extra = ["--samples", "2"] if flag == "--random" else []
    result = CliRunner().invoke(app, ["sweep", str(spec), flag, value, *extra,
                                      "-o", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert words in lines[0]
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_random_without_samples_and_swept_set_are_refused(tmp_path, env):
    spec = write_spec(tmp_path, CUBIC, "cubic.yaml")
    result = CliRunner().invoke(app, ["sweep", str(spec), "--random", "k=uniform(-2,-1)"])
    assert result.exit_code == 2 and "--samples" in result.output
    result = CliRunner().invoke(app, ["sweep", str(spec), "--grid", "k=-2:-1:2",
                                      "--set", "k=3"])
    assert result.exit_code == 2 and "also swept" in result.output


def test_scheduler_without_dask_says_how_to_install(monkeypatch):

    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    with pytest.raises(UsageError, match=r"pip install 'cdyn\[dask\]'"):
        make_executor(2, "local")
    with pytest.raises(UsageError, match="--scheduler"):
        make_executor(2, "not an address")


# --------------------------------------------------------------------------------------
# the sweep: section of a spec
# --------------------------------------------------------------------------------------


def test_sweep_section_is_validated_with_file_and_line(tmp_path):
    good = textwrap.dedent(CUBIC) + textwrap.dedent("""\
        sweep:
          grid: {k: "-2:-1:3", v: [0, 0.5]}
          random: {}
          task: run
        """)
    spec = load_spec_text(good, "good.yaml")
    assert [v.name for v in spec.sweep["grid"]] == ["k", "v"]
    assert spec.sweep["grid"][0].values == (-2.0, -1.5, -1.0)
    assert spec.sweep["grid"][1].values == (0.0, 0.5)

    bad = textwrap.dedent(CUBIC) + textwrap.dedent("""\
        sweep:
          grid:
            kk: "0:1:3"
            v: "0:1"
          random:
            k: "normal(0, 0)"
          samples: 4
          task: walk
        """)
    with pytest.raises(SpecError) as info:
        load_spec_text(bad, "bad.yaml")
    lines = info.value.lines()
    text = bad.splitlines()

    def line_of(fragment):
        return next(i for i, t in enumerate(text, 1) if fragment in t)

    assert f"bad.yaml:{line_of('kk:')}: sweep.grid.kk: no parameter named 'kk'" in lines[0]
    expected = {"sweep.grid.v": line_of('v: "0:1"'), "sweep.random.k": line_of("normal(0, 0)"),
                "sweep.task": line_of("task: walk")}
    for field_name, line in expected.items():
        assert any(ln.startswith(f"bad.yaml:{line}: {field_name}: ") for ln in lines), lines


def test_sweep_section_drives_cdyn_sweep_and_hash_ignores_it(tmp_path, env):
    """Without flags `cdyn sweep` runs the spec's section; growing the section keeps the
    results already computed (the section is not part of a task's input hash), and a
    result whose task moved to another index is found by its hash."""

    section = '\nsweep:\n  grid: {k: "-2:-1:2"}\n  task: run\n'
    path = tmp_path / "cubic.yaml"
    path.write_text(textwrap.dedent(CUBIC) + section)
    spec = load_spec(path)
    tasks = make_tasks(spec, make_plan(spec))
    first = run_sweep(tasks, tmp_path / "out", pool(2), progress=False)
    assert first.exit_code == 0 and first.executed == 2
    path.write_text(textwrap.dedent(CUBIC) + section.replace("-2:-1:2", "-2:-1:3"))
    spec = load_spec(path)
    tasks = make_tasks(spec, make_plan(spec))
    again = run_sweep(tasks, tmp_path / "out", pool(2), progress=False)
    # -2 and -1 again: skipped, -1 found by its input hash at its new index 2 (results
    # are found by hash, not by position); -1.5 is new.
    assert [t.parameters["k"] for t in tasks] == ["-2.0", "-1.5", "-1.0"]
    assert again.counts["resumed"] == 2 and again.executed == 1
    assert sorted(p.name for p in task_files(tmp_path / "out")) == sorted(
        t.file_name for t in tasks)
    assert summary(tmp_path / "out")["file"] == [t.file_name for t in tasks]
    # The command line without flags takes the section; --random alone keeps sweep.grid.
    result = CliRunner().invoke(app, ["sweep", str(path), "-o", str(tmp_path / "out"),
                                      "--workers", "1", "--quiet"])
    assert result.exit_code == 0, result.output
    assert "sweep: 3 tasks" in result.output and "(resumed)          3" in result.output
    plan = make_plan(spec, random=["v=uniform(0,1)"], samples=2, seed=0)
    assert plan.names == ("k", "v") and plan.size == 6


# --------------------------------------------------------------------------------------
# local pool: equal to direct runs, failures isolated, compile once
# --------------------------------------------------------------------------------------


def test_local_pool_grid_equals_direct_runs_and_isolates_failures(tmp_path, cache, env):
    spec = write_spec(tmp_path, CUBIC, "cubic.yaml")
    fresh_cache = tmp_path / "fresh-cache"
    env = {**env, "CDYN_CACHE_DIR": str(fresh_cache)}
    out = tmp_path / "sweep"
    result = cdyn(env, "sweep", spec, "--grid", "k=-1,-0.5,1", "--grid", "v=0:0.2:2",
                  "--workers", "2", "-o", out, "--quiet")
    assert result.returncode == 3, result.stdout + result.stderr  # a task failed
    s = summary(out)
    assert s["index"] == list(range(6))
    k, v = s["inputs"]["k"], s["inputs"]["v"]
    assert k.tolist() == [-1, -1, -0.5, -0.5, 1, 1] and v.tolist() == [0, 0.2] * 3
    for i in range(6):
        expect_fail = k[i] == 1
        assert s["status"][i] == ("failed" if expect_fail else "ok"), s["message"][i]
        if expect_fail:
            assert "failed at t=" in s["message"][i]
            t_fail = float(s["message"][i].split("failed at t=")[1].split(":")[0])
            if v[i] == 0:  # blow-up time 1.854 / sqrt(k) (see CUBIC)
                assert abs(t_fail - 1.8541) < 1e-3
        task = read_result(out / s["file"][i])
        sets = {"k": repr(float(k[i])), "v": repr(float(v[i]))}
        direct = direct_run(spec, sets, tmp_path / f"d{i}.h5")
        assert task["status"] == direct["status"]
        for key in ("t", "q", "q_dot"):
            assert np.array_equal(task[key], direct[key]), (i, key)  # bit for bit
        for name, value in direct["metrics"].items():
            assert s["metrics"][name][i] == value, (i, name)
        assert s["cost"]["n_steps"][i] > 0 and s["cost"]["nfev"][i] > s["cost"]["n_steps"][i]
    assert "ok" in result.stdout and "failed" in result.stdout  # the final table
    # Compilation paid once: one library in the fresh cache, every worker found it there.
    assert len(list((fresh_cache / "models").glob("*.so"))) == 1
    for name in s["file"]:
        with h5py.File(out / name, "r") as f:
            assert f["solver"].attrs["backend"] == "compiled"
            assert f["solver"].attrs["backend_cache"] == "hit"
    csv_lines = (out / "summary.csv").read_text().splitlines()
    assert len(csv_lines) == 7 and csv_lines[0].startswith("index,file,spec,task,status")


def test_parameter_value_the_spec_refuses_is_a_failed_row(tmp_path, env):
    """m = -1 makes M = diag(m, 1) indefinite: `cdyn run --set m=-1` refuses it (exit 2,
    FILE:LINE: mass: ...); in a sweep it is one failed row, recorded, and skipped on resume."""

    path = write_spec(tmp_path, """\
        cdyn: 1
        name: massy
        coordinates: [x1, x2]
        parameters:
          m: 1
        mass: [m, 1]
        forces: ["-x1", "-x2"]
        constraints:
          holonomic: ["x1 - x2"]
        initial:
          q: {x1: 1}
        simulate:
          t_end: 1
        """, "massy.yaml")
    direct = CliRunner().invoke(app, ["run", str(path), "--set", "m=-1", "-o",
                                      str(tmp_path / "d.h5")])
    assert direct.exit_code == 2
    spec = load_spec(path)
    tasks = make_tasks(spec, make_plan(spec, grid=["m=1,-1"]))
    first = run_sweep(tasks, tmp_path / "out", pool(1), progress=False)
    assert first.exit_code == 3 and first.counts["ok"] == 1 and first.counts["failed"] == 1
    s = summary(tmp_path / "out")
    assert s["status"] == ["ok", "failed"]
    assert s["message"][1] == direct.output.strip()  # the same FILE:LINE: field: message
    assert f"{path}:6: mass: mass matrix is not positive definite" in s["message"][1]
    again = run_sweep(tasks, tmp_path / "out", pool(1), progress=False)
    assert again.executed == 0 and again.counts["resumed"] == 2 and again.exit_code == 3


def test_random_initial_perturbations_are_seeded(tmp_path, env):
    """--initial q.x1=+normal(0,1e-3): x1(0) = 1 + draw; draws from default_rng(seed)."""

    spec = load_spec(write_spec(tmp_path, CUBIC, "cubic.yaml"))
    plan = make_plan(spec, initial=["q.x1=+normal(0,1e-3)"], random=["v=uniform(0,0.1)"],
                     samples=3, seed=7)
    outcome = run_sweep(make_tasks(spec, plan), tmp_path / "mc", pool(2),
                        progress=False, plan=plan)
    assert outcome.exit_code == 0
    rng = np.random.default_rng(7)  # variables are drawn in name order: q.x1, then v
    dx, dv = rng.normal(0, 1e-3, 3), rng.uniform(0, 0.1, 3)
    s = summary(tmp_path / "mc")
    assert s["inputs"]["q.x1"].tolist() == dx.tolist()
    assert s["inputs"]["v"].tolist() == dv.tolist()
    for i in range(3):
        with h5py.File(tmp_path / "mc" / s["file"][i], "r") as f:
            assert f["initial/q_given"][0] == 1.0 + dx[i]
            assert f["initial/q_dot_given"][0] == dv[i]
    assert s["attrs"]["seed"] == 7 and json.loads(s["attrs"]["offsets"]) == ["q.x1"]


# --------------------------------------------------------------------------------------
# resume, --force, signals
# --------------------------------------------------------------------------------------


def test_resume_skips_finished_tasks_and_force_recomputes(tmp_path, env):

    spec = load_spec(write_spec(tmp_path, CUBIC, "cubic.yaml"))
    plan = make_plan(spec, grid=["k=-2:-1:2", "v=0,0.1"])
    tasks = make_tasks(spec, plan)
    out = tmp_path / "out"
    first = run_sweep(tasks, out, pool(2), progress=False, plan=plan)
    assert first.executed == 4 and first.counts["ok"] == 4
    stamps = {p.name: p.stat().st_mtime_ns for p in task_files(out)}
    (out / tasks[2].file_name).unlink()
    with h5py.File(out / tasks[3].file_name, "r+") as f:  # a result of other inputs
        f.attrs["sweep_input_hash"] = "0" * 64
    again = run_sweep(tasks, out, pool(2), progress=False, plan=plan)
    assert again.executed == 2 and again.counts["resumed"] == 2
    now = {p.name: p.stat().st_mtime_ns for p in task_files(out)}
    for t in tasks[:2]:
        assert now[t.file_name] == stamps[t.file_name]  # untouched
    assert summary(out)["status"] == ["ok"] * 4
    forced = run_sweep(tasks, out, pool(2), force=True, progress=False)
    assert forced.executed == 4 and forced.counts["resumed"] == 0


def test_a_killed_worker_loses_tasks_not_results(tmp_path, env):
    """SIGKILL one worker mid-sweep: its tasks have no row (not 'failed'), the results that
    were published stay, no staging file is left, and a re-run computes the rest."""


    spec = load_spec(write_spec(tmp_path, SLOW, "slow.yaml"))
    tasks = make_tasks(spec, make_plan(spec, grid=["k=-2:-1:6"]))
    out = tmp_path / "out"
    executor = pool(2)
    killed = kill_a_worker_after_the_first_result(executor, out)
    outcome = run_sweep(tasks, out, executor, progress=False)
    assert killed, "no worker to kill"
    assert outcome.exit_code == 3 and outcome.lost >= 1
    assert outcome.counts.get("failed", 0) == 0  # lost is not failed
    assert outcome.counts["ok"] + outcome.counts["not run"] == 6
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert len(task_files(out)) == outcome.counts["ok"]
    again = run_sweep(tasks, out, pool(2), progress=False)
    assert again.exit_code == 0 and again.counts["resumed"] == outcome.counts["ok"]


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_leaves_a_consistent_folder_and_resume_completes(tmp_path, env, sig, code):
    spec = write_spec(tmp_path, SLOW, "slow.yaml")
    out = tmp_path / "out"
    args = [str(CDYN), "sweep", str(spec), "--grid", "k=-2:-1:8", "--workers", "2",
            "-o", str(out), "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    deadline = time.monotonic() + 90
    while len(task_files(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep ended before the signal (make tasks longer)"
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stdout + stderr
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.startswith(".")], names  # no temporary files
    files = task_files(out)
    assert 2 <= len(files) < 8
    for path in files:  # every result present is complete and readable
        with h5py.File(path, "r") as f:
            assert f.attrs["status"] == "ok" and len(f["t"]) == 51
            assert len(f.attrs["sweep_input_hash"]) == 64
    s = summary(out)
    assert sorted(s["file"]) == [p.name for p in files], (s["file"], stdout)
    assert not s["attrs"]["all_done"]
    if sig == signal.SIGTERM:
        return  # resuming is the same after either signal; done once, below, for SIGINT
    stamps = {p.name: p.stat().st_mtime_ns for p in files}
    result = cdyn(env, *args[1:])
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"(resumed)    {len(files):>7}" in result.stdout
    assert all(p.stat().st_mtime_ns == stamps[p.name] for p in files)
    assert len(task_files(out)) == 8 and summary(out)["attrs"]["all_done"]


# --------------------------------------------------------------------------------------
# Dask: a real LocalCluster of 2 worker processes
# --------------------------------------------------------------------------------------


def test_dask_local_cluster_grid_equals_local_pool_and_direct_runs(tmp_path, env):
    """Example 8A over a 2 x 2 (k1, k2) grid on a real LocalCluster of 2 processes."""
    pytest.importorskip("distributed")
    grid = ["--grid", "k1=-1,1", "--grid", "k2=-1,1", "--t-end", "5"]
    dask_out, pool_out = tmp_path / "dask", tmp_path / "pool"
    result = cdyn(env, "sweep", EX08A, *grid, "--scheduler", "local", "--workers", "2",
                  "-o", dask_out, "--quiet", timeout=180)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Dask LocalCluster, 2 worker processes" in result.stdout
    result = cdyn(env, "sweep", EX08A, *grid, "--workers", "2", "-o", pool_out, "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    a, b = summary(dask_out), summary(pool_out)
    assert a["file"] == b["file"] and a["status"] == b["status"] == ["ok"] * 4
    assert a["inputs"]["k1"].tolist() == [-1, -1, 1, 1]
    assert a["inputs"]["k2"].tolist() == [-1, 1, -1, 1]
    for group in ("inputs", "metrics"):
        assert a[group].keys() == b[group].keys()
        for name in a[group]:
            assert np.array_equal(a[group][name], b[group][name]), name
    for i, name in enumerate(a["file"]):
        sets = {"k1": repr(float(a["inputs"]["k1"][i])), "k2": repr(float(a["inputs"]["k2"][i]))}
        direct = direct_run(EX08A, sets, tmp_path / f"direct{i}.h5", t_end=5.0)
        task = read_result(dask_out / name)
        for key in ("t", "q", "q_dot"):
            assert np.array_equal(task[key], direct[key]), (name, key)
        for metric, value in direct["metrics"].items():
            assert a["metrics"][metric][i] == value, (name, metric)


# --------------------------------------------------------------------------------------
# equilibria sweeps, batch, the stability map
# --------------------------------------------------------------------------------------


def test_equilibria_sweep_verdicts_and_stability_map(tmp_path, env):
    from cdyn.engine.figures._common import read_png_text

    spec = write_spec(tmp_path, DAMPED, "damped.yaml")
    out = tmp_path / "eq"
    result = cdyn(env, "sweep", spec, "--grid", "k=-1,1", "--grid", "c=0.5,1",
                  "--task", "equilibria", "--workers", "2", "-o", out, "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    s = summary(out)
    unstable = s["verdicts"]["conditionally unstable"]
    asymptotic = s["verdicts"]["conditionally asymptotically stable"]
    for i, k in enumerate(s["inputs"]["k"]):  # hand derivation: see DAMPED
        assert s["verdicts"]["sets"][i] == 1
        assert (unstable[i], asymptotic[i]) == ((1, 0) if k < 0 else (0, 1))
    png = tmp_path / "map.png"
    result = CliRunner().invoke(app, ["plot", "stability-map", str(out), "-o", str(png)])
    assert result.exit_code == 0, result.output
    meta = json.loads(read_png_text(png)["cdyn"])
    assert meta["measured"]["conditionally unstable"] == 2
    assert meta["measured"]["conditionally asymptotically stable"] == 2
    result = CliRunner().invoke(app, ["plot", "stability-map", str(out), "-o", str(png),
                                      "--option", "x=nope"])
    assert result.exit_code == 2 and "no column 'nope'" in result.output


def test_batch_runs_each_spec_once(tmp_path, env):
    a = write_spec(tmp_path, CUBIC, "a.yaml")
    b = write_spec(tmp_path, DAMPED, "b.yaml")
    out = tmp_path / "batch"
    result = cdyn(env, "batch", a, b, "-o", out, "--workers", "2", "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    s = summary(out)
    assert s["status"] == ["ok", "ok"]
    assert s["file"][0].startswith("cubic_pair-00000-") and s["file"][1].startswith(
        "damped_pair-00001-")
    direct = direct_run(a, {}, tmp_path / "direct.h5")
    assert np.array_equal(read_result(out / s["file"][0])["q"], direct["q"])


# --------------------------------------------------------------------------------------
# what a sweep retries, what it hashes, signals on shutdown, run flags
# --------------------------------------------------------------------------------------


def test_unexpected_exception_in_a_task_does_not_stop_the_sweep(tmp_path, env):
    """A task raising a non-CdynError (here a RunRequest field that does not
    exist: TypeError in the driver's warm-up and in the worker) is one failed row
    "internal error: TypeError: ..." that is not published (a re-run retries it); it used
    to os._exit the worker, break the pool and lose every queued task. A Task whose offset
    names a coordinate the spec lacks (a KeyError before) is a clean failed row."""
    import dataclasses


    spec = load_spec(write_spec(tmp_path, CUBIC, "cubic.yaml"))
    tasks = make_tasks(spec, make_plan(spec, grid=["k=-2:-1:5"]))
    tasks[1] = dataclasses.replace(tasks[1], request={"no_such_option": 1})
    tasks[3] = dataclasses.replace(tasks[3], initial={"q.nope": (0.0, True)})
    out = tmp_path / "out"
    first = run_sweep(tasks, out, pool(2), progress=False)
    assert first.exit_code == 3 and first.lost == 0, status_table(first)
    assert first.counts["ok"] == 3 and first.counts["failed"] == 2
    s = summary(out)
    assert s["status"] == ["ok", "failed", "ok", "failed", "ok"]
    assert s["message"][1].startswith("internal error: TypeError: ")
    assert "no coordinate 'nope'" in s["message"][3]
    assert not (out / tasks[1].file_name).exists()  # not a result: retried
    assert (out / tasks[3].file_name).exists()  # the task's own bad input: a result
    again = run_sweep(tasks, out, pool(2), progress=False)
    assert again.executed == 1 and again.counts["resumed"] == 4


def test_worker_death_restarts_the_pool_and_runs_the_queue(tmp_path, env):
    """A worker killed by SIGKILL (as by the OOM killer) breaks the pool;
    the tasks it was running are lost (no row), the pool is started again and every task
    not yet started still runs in this sweep."""


    spec = load_spec(write_spec(tmp_path, SLOW, "slow.yaml"))
    tasks = make_tasks(spec, make_plan(spec, grid=["k=-2:-1:8"]))
    out = tmp_path / "out"
    executor = pool(2)
    kill_a_worker_after_the_first_result(executor, out)
    outcome = run_sweep(tasks, out, executor, progress=False)
    assert executor.rebuilds >= 1
    # The tasks of the chunks in flight on the broken pool are lost, no more: one chunk
    # per worker, each at most an even share of the 8 tasks for twice the workers
    # (driver.ChunkSizes), so 2 chunks of up to ceil(8 / 4) = 2 tasks when the tasks run
    # fast enough to be sent two at a time (a quiet machine), 1 task each otherwise.
    in_flight = 2 * math.ceil(8 / (2 * 2))
    assert 1 <= outcome.lost <= in_flight
    assert outcome.counts["ok"] == 8 - outcome.lost
    assert outcome.counts.get("failed", 0) == 0


def test_quoted_top_level_key_after_the_sweep_section_is_hashed(tmp_path):
    """The sweep: section is cut from the parsed YAML, so a quoted key after
    it ("simulate":) is part of the input hash; editing the section itself is not."""

    def tasks_of(sweep_grid: str, t_end: str):
        text = textwrap.dedent(CUBIC).replace(
            "simulate:\n  t_end: 5\n  rtol: 1e-9\n  atol: 1e-12\n", "") + (
            f'sweep:\n  grid: {{k: "{sweep_grid}"}}\n"simulate":\n  t_end: {t_end}\n'
            "  rtol: 1e-9\n")
        spec = load_spec_text(text, "cubic.yaml")
        assert spec.simulate.t_end == float(t_end)
        return make_tasks(spec, make_plan(spec))

    base = tasks_of("-2:-1:2", "5")
    assert [t.input_hash for t in tasks_of("-2:-1:2", "7")] != [t.input_hash for t in base]
    grown = tasks_of("-2:-1:3", "5")
    assert grown[0].input_hash == base[0].input_hash
    assert grown[2].input_hash == base[1].input_hash


def test_write_failures_are_not_run_and_resume_computes_them(tmp_path, env):
    """Results that cannot be written (RLIMIT_FSIZE: EFBIG) are "not run":
    nothing is published and the message names the task's final file (not the staging
    file, no "earlier result is kept"); a re-run without the limit computes them all."""
    import resource

    spec = write_spec(tmp_path, CUBIC, "cubic.yaml")
    out = tmp_path / "out"
    args = [str(CDYN), "sweep", str(spec), "--grid", "k=-2:-1:3", "--workers", "2",
            "-o", str(out), "--quiet"]
    limit = 20_000  # a result is ~26 kB, the empty summary ~15 kB

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120,
                            preexec_fn=small_files)
    assert result.returncode == 3, result.stdout + result.stderr
    assert "not run            3" in result.stdout
    assert not task_files(out) and not [p for p in out.iterdir() if p.name.startswith(".")]
    lines = [ln for ln in result.stdout.splitlines() if ln.strip().startswith("not run      #")]
    assert len(lines) == 3
    for line in lines:
        assert f"cannot write {out}/task-0000" in line and ".h5: " in line, line
        assert "stage" not in line and "earlier result" not in line, line
    again = cdyn(env, *args[1:])
    assert again.returncode == 0, again.stdout + again.stderr
    assert "3 executed" in again.stdout and len(task_files(out)) == 3


def test_wall_time_budget_stops_are_recomputed_on_resume(tmp_path, env):
    """A run stopped by simulate.max_wall_time (how far it gets depends on
    the load) is published with retryable set, and resume computes it again."""

    text = SLOW.replace("backend: python", "backend: python\n      max_wall_time: 1e-3")
    spec = load_spec(write_spec(tmp_path, text, "budget.yaml"))
    tasks = make_tasks(spec, make_plan(spec, grid=["k=-2,-1"]))
    out = tmp_path / "out"
    first = run_sweep(tasks, out, pool(1), progress=False)
    assert first.counts["failed"] == 2
    assert all("max_wall_time" in r["message"] for r in first.rows)
    assert read_result_row(out / tasks[0].file_name)[1]["retryable"] is True
    again = run_sweep(tasks, out, pool(1), progress=False)
    assert again.executed == 2 and again.counts["resumed"] == 0


def test_unseeded_monte_carlo_reuses_the_folders_seed(tmp_path, env):
    """Without --seed the chosen seed is kept in DIR/sweep-seed, so re-running
    the same command draws the same samples and resumes; the table prints the seed."""
    spec = write_spec(tmp_path, CUBIC, "cubic.yaml")
    out = tmp_path / "mc"
    args = ["sweep", str(spec), "--random", "v=uniform(0,0.1)", "--samples", "2",
            "--workers", "1", "-o", str(out), "--quiet"]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    seed = int((out / "sweep-seed").read_text())
    assert f"seed         {seed}, chosen now and kept in sweep-seed" in first.output
    inputs = summary(out)["inputs"]["v"].tolist()
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    assert f"seed         {seed}, reused from sweep-seed" in again.output
    assert "(resumed)          2" in again.output
    assert summary(out)["inputs"]["v"].tolist() == inputs
    other = CliRunner().invoke(app, [*args, "--seed", "5"])  # an explicit seed wins
    assert other.exit_code == 0 and int((out / "sweep-seed").read_text()) == 5


def test_sweep_interrupted_is_not_an_exception_and_shutdown_holds_signals(tmp_path):
    """The driver's interrupt (Interrupted) passes every `except Exception` (Dask's handler
    of a task's own error, suppress(Exception) in cancel/close); a signal arriving during
    an executor's cancel()/close() is held until both are done, then delivered."""
    assert not issubclass(Interrupted, Exception)
    calls = []

    class Probe(Executor):
        def start(self):
            calls.append("start")

        def imap_unordered(self, fn, items, *args):
            return iter(())

        def cancel(self):
            calls.append("cancel")
            os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C during shutdown
            time.sleep(0.05)
            calls.append("cancel done")

        def close(self):
            calls.append("close")

        def describe(self):
            return "probe"

    # Python's own SIGINT handler, whatever this process inherited: a suite started in the
    # background by a non-interactive shell inherits SIGINT ignored, and an ignored signal
    # is (rightly) not raised again after the shutdown.
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt), Probe():
            raise Interrupted("SIGTERM")
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert calls == ["start", "cancel", "cancel done", "close"]


@pytest.mark.parametrize("value, words", [
    ("inf", "--t-end: must be a finite number, got inf"),
    ("-1", "--t-end: must be greater than t_start (0), got -1"),
])
def test_sweep_t_end_is_validated_like_cdyn_run(tmp_path, env, value, words):
    """`cdyn sweep --t-end` is checked once before any task, with the same
    one-line message and exit 2 as `cdyn run`."""
    spec = write_spec(tmp_path, CUBIC, "cubic.yaml")
    direct = CliRunner().invoke(app, ["run", str(spec), "--t-end", value, "-o",
                                      str(tmp_path / "d.h5")])
    result = CliRunner().invoke(app, ["sweep", str(spec), "--grid", "k=-2,-1", "--t-end",
                                      value, "-o", str(tmp_path / "out")])
    assert direct.exit_code == result.exit_code == 2
    assert result.output == direct.output and words in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
