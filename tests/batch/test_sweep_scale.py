"""Sweeps of many short tasks: the worker's reuse of a spec's model and initial state,
chunked dispatch, summary-only sweeps and their journal, and workers that exit when the
driver is killed with SIGKILL.

Expectations are independent of the sweep code: Example 1's consistent initial velocity
x1_dot(0) = g + c2 c4 (Eq. 14 of the paper, by hand: d/dt of x1 = x2^2/2 + g sin t at
t = 0), direct `cdyn run`-equivalent engine calls of each parameter set (engine
``load_spec`` + ``run``, no sweep code, compared to the integration tolerance), chunk sizes
worked out by hand, and the process table read from /proc.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from cdyn.engine.batch.driver import CHUNK_S, MAX_CHUNK, ChunkSizes, run_sweep
from cdyn.engine.batch.executors import LocalPoolExecutor, run_chunk
from cdyn.engine.batch.journal import JOURNAL, read_journal
from cdyn.engine.batch.plan import make_plan
from cdyn.engine.batch.tasks import make_tasks
from cdyn.engine.batch.worker import CACHE, execute_task, worker_init
from cdyn.engine.run.request import RunRequest
from cdyn.engine.run.simulate import run as run_spec
from cdyn.engine.spec.document import load_spec
from tests.helpers import CDYN, PAPER_SPECS, read_result, write_spec

EX01 = PAPER_SPECS / "ex01_nonautonomous_parabola.yaml"

# x'' = k x^3 on the line x1 = x2 (as in test_sweep.py), on the Python backend and long
# enough (~0.1-0.5 s a task) that the driver can be killed while workers run.
SLOW = """\
    cdyn: 1
    name: slow_pair
    coordinates: [x1, x2]
    parameters:
      k: -1
    forces: ["k*x1**3", "k*x2**3"]
    constraints:
      holonomic: ["x1 - x2"]
    initial:
      q: {x1: 1, x2: 1}
    simulate:
      t_end: 40
      rtol: 1e-9
      atol: 1e-12
      backend: python
    output:
      samples: 51
    """

# x'' = -a x^p (an exponent: p is structural, substituted before the derivation).
POWER = """\
    cdyn: 1
    name: power
    coordinates: [x]
    parameters:
      a: 1
      p: 1
    forces: ["-a*x**p"]
    initial:
      q: {x: 1}
      q_dot: {x: 0}
    simulate:
      t_end: 1
      rtol: 1e-10
      atol: 1e-12
    output:
      samples: 11
    """


@pytest.fixture
def env(tmp_path_factory, monkeypatch) -> dict:
    cache = tmp_path_factory.mktemp("cdyn-cache")
    monkeypatch.setenv("CDYN_CACHE_DIR", str(cache))
    return {**os.environ, "CDYN_CACHE_DIR": str(cache)}


def pool(workers: int) -> LocalPoolExecutor:
    return LocalPoolExecutor(workers, initializer=worker_init)


# --------------------------------------------------------------------------------------
# the worker's reuse of a derived model
# --------------------------------------------------------------------------------------


def test_reused_model_gives_each_task_its_own_initial_state_and_trajectory(tmp_path, env):
    """Tasks of Example 1 over g and c2 in one process: one derivation; each task's
    x1_dot(0) is its own g + c2 c4 (the initial state depends on g through the constraint
    and is not taken from another task), and each trajectory equals a direct run of the
    same values to the integration tolerance."""
    spec = load_spec(EX01)
    tasks = make_tasks(spec, make_plan(spec, grid=["g=0.5,1,2", "c2=0.3,0.5"]), {},
                       {"t_end": 2.0})
    derived = CACHE.derived
    for task in tasks:
        row = execute_task(task, str(tmp_path))
        assert row["status"] == "ok", row["message"]
    assert CACHE.derived == derived + 1  # parameters are runtime inputs: one model
    for task in tasks:
        g, c2 = float(task.parameters["g"]), float(task.parameters["c2"])
        with h5py.File(tmp_path / task.file_name, "r") as f:
            q0, q_dot0 = f["initial/q0"][()], f["initial/q_dot0"][()]
        assert q0[0] == pytest.approx(c2 ** 2 / 2, abs=1e-12)
        assert q_dot0[0] == pytest.approx(g + c2 * 0.5, abs=1e-12)
        swept = read_result(tmp_path / task.file_name)
        run_spec(load_spec(EX01, dict(task.parameters)), tmp_path / "direct.h5",
                 RunRequest(t_end=2.0), progress=False)
        direct = read_result(tmp_path / "direct.h5")
        assert np.allclose(swept["t"], direct["t"], rtol=0, atol=1e-12)
        assert np.allclose(swept["q"], direct["q"], rtol=1e-9, atol=1e-9)


def test_a_structural_parameter_gets_a_model_per_value(tmp_path, env):
    """A sweep over the factor a reuses one model (x'' = -a x at p = 1: x(1) = cos sqrt(a));
    p in an exponent is substituted before the derivation, so each value of p is a model
    of its own."""
    spec = load_spec(write_spec(tmp_path, POWER, "power.yaml"))
    derived = CACHE.derived
    for task in make_tasks(spec, make_plan(spec, grid=["a=0.5,1,2"])):
        row = execute_task(task, str(tmp_path))
        a = float(task.parameters["a"])
        x_end = read_result(tmp_path / task.file_name)["q"][-1, 0]
        assert x_end == pytest.approx(np.cos(np.sqrt(a)), abs=1e-8), row
    assert CACHE.derived == derived + 1
    for task in make_tasks(spec, make_plan(spec, grid=["p=2,3"])):
        assert execute_task(task, str(tmp_path))["status"] == "ok"
    assert CACHE.derived == derived + 3


# --------------------------------------------------------------------------------------
# chunks
# --------------------------------------------------------------------------------------


def test_chunk_sizes_follow_task_times():
    """1 before any task finished; then CHUNK_S / mean task time, at most MAX_CHUNK and at
    most an even share of what is left for twice the workers."""
    sizes = ChunkSizes(workers=2)
    assert sizes(1000) == 1
    for _ in range(4):
        sizes.observe({"cost": {"wall_s": 0.01}})
    assert sizes(10_000) == int(CHUNK_S / 0.01)
    assert sizes(40) == 10  # ceil(40 / 4)
    assert sizes(1) == 1
    sizes.observe({"cost": {}})  # a row without a time counts nothing
    for _ in range(1000):
        sizes.observe({"cost": {"wall_s": 1e-9}})
    assert sizes(10 ** 6) == MAX_CHUNK


def _square_or_fail(x: int, offset: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x * x + offset


def test_chunked_pool_yields_every_item_once_and_isolates_errors():
    """Chunks of 3 over 10 items: each position once with its own result, and the one item
    that raises is its own error (the rest of its chunk still runs)."""
    assert run_chunk(_square_or_fail, [1, 3, 2], 10)[0] == (11, None)
    with pool(2) as executor:
        out = {pos: (res, err) for pos, res, err in
               executor.imap_unordered(_square_or_fail, list(range(10)), 1, chunksize=3)}
    assert sorted(out) == list(range(10))
    assert all(out[i] == (i * i + 1, None) for i in range(10) if i != 3)
    assert out[3][0] is None and str(out[3][1]) == "three"


# --------------------------------------------------------------------------------------
# summary-only sweeps
# --------------------------------------------------------------------------------------


def test_summary_only_writes_no_task_file_and_resumes_from_its_journal(tmp_path, env):
    """--summary-only: only summary.h5, summary.csv and the journal; the rows' metrics are
    those of direct runs; a re-run resumes every task from the journal, a line cut short
    by a kill is computed again, --force recomputes all."""
    spec = load_spec(EX01)
    tasks = make_tasks(spec, make_plan(spec, grid=["k1=0.5:1.5:4", "k2=-1,-0.5"]), {},
                       {"t_end": 2.0})
    out = tmp_path / "out"
    first = run_sweep(tasks, out, pool(2), progress=False, summary_only=True)
    assert first.exit_code == 0 and first.executed == 8
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["summary.h5", "summary.csv", JOURNAL])
    with h5py.File(out / "summary.h5", "r") as f:
        assert [v.decode() for v in f["file"][()]] == [""] * 8
        drift = f["metrics/max_abs_holonomic"][()]
        index = f["index"][()].tolist()
    assert index == list(range(8))
    for task, value in zip(tasks, drift, strict=True):
        run_spec(load_spec(EX01, dict(task.parameters)), tmp_path / "d.h5",
                 RunRequest(t_end=2.0), progress=False)
        direct = read_result(tmp_path / "d.h5")["metrics"]["max_abs_holonomic"]
        assert value <= 1e-12 and direct <= 1e-12  # both hold the constraint to rounding
    again = run_sweep(tasks, out, pool(2), progress=False, summary_only=True)
    assert again.executed == 0 and again.counts["resumed"] == 8
    assert all(r["file"] == "" for r in again.rows)

    lines = (out / JOURNAL).read_text().splitlines(keepends=True)
    cut = json.loads(lines[-1])["index"]
    (out / JOURNAL).write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])
    assert len(read_journal(out)) == 7
    resumed = run_sweep(tasks, out, pool(2), progress=False, summary_only=True)
    assert resumed.executed == 1 and resumed.counts["resumed"] == 7
    assert [r["index"] for r in resumed.rows if not r["resumed"]] == [cut]
    assert len(read_journal(out)) == 8
    forced = run_sweep(tasks, out, pool(2), progress=False, summary_only=True, force=True)
    assert forced.executed == 8 and len((out / JOURNAL).read_text().splitlines()) == 8


def test_summary_only_sigint_writes_the_summary_and_resume_completes(tmp_path, env):
    """Ctrl-C of a summary-only sweep: exit 130, the summary lists exactly the rows of the
    journal (all_done false), no temporary file; the same command resumes those rows and
    computes the rest."""
    spec = write_spec(tmp_path, SLOW, "slow.yaml")
    out = tmp_path / "out"
    args = [str(CDYN), "sweep", str(spec), "--grid", "k=-2:-1:12", "--workers", "2", "-o",
            str(out), "--quiet", "--summary-only"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    deadline = time.monotonic() + 120
    while len(read_journal(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep ended before the signal (make tasks longer)"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["summary.h5", "summary.csv", JOURNAL])
    journal = read_journal(out)
    with h5py.File(out / "summary.h5", "r") as f:
        assert not f.attrs["all_done"]
        assert sorted(f["index"][()].tolist()) == sorted(r["index"] for r in journal.values())
    assert 2 <= len(journal) < 12
    again = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"(resumed)    {len(journal):>7}" in again.stdout
    with h5py.File(out / "summary.h5", "r") as f:
        assert f.attrs["all_done"] and f["index"][()].tolist() == list(range(12))


def test_summary_only_through_the_cli_says_so(tmp_path, env):
    out = tmp_path / "out"
    result = subprocess.run([str(CDYN), "sweep", str(EX01), "--grid", "k1=1,2", "--t-end",
                             "1", "-o", str(out), "--workers", "1", "--summary-only",
                             "--quiet"], capture_output=True, text=True, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "no task files: --summary-only" in result.stdout
    assert not list(out.glob("task-*.h5"))


# --------------------------------------------------------------------------------------
# kill -9 of the driver
# --------------------------------------------------------------------------------------


def _children() -> dict[int, int]:
    """pid -> parent pid of every process (from /proc), zombies left out."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if fields[0] != "Z":
            out[int(entry.name)] = int(fields[1])
    return out


def _descendants(root: int) -> set[int]:
    table = _children()
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, parent in table.items() if parent in frontier} - found
        found |= frontier
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_kill_9_of_the_driver_leaves_no_process_behind(tmp_path, env):
    """SIGKILL of `cdyn sweep` while its workers run: the workers (and with them the
    forkserver and multiprocessing's resource tracker) exit within a few seconds instead
    of waiting for tasks forever as orphans."""
    spec = write_spec(tmp_path, SLOW, "slow.yaml")
    out = tmp_path / "out"
    proc = subprocess.Popen([str(CDYN), "sweep", str(spec), "--grid", "k=-2:-1:40",
                             "--workers", "2", "-o", str(out), "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("task-*.h5")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended before the kill"
            time.sleep(0.05)
        tree = _descendants(proc.pid)
        assert len(tree) >= 3, tree  # forkserver and two workers (and a resource tracker)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    deadline = time.monotonic() + 10
    while (left := tree & set(_children())) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not left, {pid: Path(f"/proc/{pid}/cmdline").read_bytes()[:120] for pid in left}


def test_journal_ignores_what_is_not_a_row(tmp_path):
    (tmp_path / JOURNAL).write_text(textwrap.dedent("""\
        {"input_hash": "a", "index": 0, "status": "ok"}
        not json
        [1, 2]
        {"index": 1}
        {"input_hash": "a", "index": 5, "status": "failed"}
        {"input_hash": "b", "ind"""))
    rows = read_journal(tmp_path)
    assert list(rows) == ["a"] and rows["a"]["index"] == 5
