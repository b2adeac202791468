"""Sweep-store rows of `make bench`: Example 1 at t_end = 10 over a k1 x k2 grid of 2000
tasks (500 with --quick), 2 workers, WITH every trajectory kept (``cdyn sweep --store``),
against the same sweep with ``--summary-only`` (no trajectories) measured in the same run,
the two interleaved, whole `cdyn sweep` processes with a warm compiled-model cache.

- tasks/s of ``--store`` as the sweep's table reports it (executed tasks over the driver's
  elapsed time: pool start, every task, every part, the summary and the combined store);
  target >= 200;
- its ratio to ``--summary-only``'s tasks/s (what the trajectories cost; on a loaded
  machine the ratio is the figure to read); target >= 0.8;
- the store opened as one xarray Dataset (``cdyn.open_sweep``): its dimensions and the
  swept inputs as coordinates (skipped with a note without xarray).
- the CPU time per task in one process, store against no trajectories (the worker's
  execute_task and end of chunk, chunks of 100 tasks interleaved): what the store costs,
  measured in CPU time, which a loaded machine changes much less than wall time;
- one sweep with a result file per task (the default) on 500 tasks, for scale.
"""

from __future__ import annotations

import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CDYN = str(Path(sys.executable).with_name("cdyn"))
EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
#: k1 values x k2 values of the grid (2000 and 500 tasks).
GRID = {False: (40, 50), True: (20, 25)}
WORKERS = 2


def _sweep(out: Path, env: dict, grid: tuple, mode: str | None) -> tuple[float, float]:
    """(process wall time, the table's tasks/s) of one fresh sweep; ``mode`` is
    ``--store``, ``--summary-only`` or None (a file per task)."""
    n1, n2 = grid
    args = [CDYN, "sweep", str(EX01), "--grid", f"k1=0.5:1.5:{n1}", "--grid",
            f"k2=-1.5:-0.5:{n2}", "--t-end", "10", "-o", str(out), "--workers",
            str(WORKERS), "--quiet"] + ([mode] if mode else [])
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=3600)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise RuntimeError(f"sweep failed ({proc.returncode}): {proc.stdout}{proc.stderr}")
    return wall, float(re.search(r"\(([\d.]+) tasks/s\)", proc.stdout).group(1))


def _open(folder: Path, n_tasks: int) -> tuple[bool | None, str]:
    """Whether the store opens as one Dataset with ``n_tasks`` tasks and k1, k2 on them."""
    try:
        import xarray  # noqa: F401
    except ImportError:
        return None, "xarray not installed (pip install 'cdyn[xarray]')"
    import cdyn

    with cdyn.open_sweep(folder) as ds:
        ok = (dict(ds.sizes).get("task") == n_tasks and ds.q.dims == ("task", "t", "coordinate")
              and {"k1", "k2"} <= set(ds.coords) and int(ds.n_samples.min()) == 201)
        started = time.perf_counter()
        ds.q.load()
        note = (f"dims {dict(ds.sizes)}, coords {sorted(ds.coords)}; "
                f"q loaded in {time.perf_counter() - started:.2f} s "
                f"({ds.q.values.nbytes / 1e6:.1f} MB), file "
                f"{(folder / 'trajectories.h5').stat().st_size / 1e6:.1f} MB")
    return ok, note


def _cpu_per_task(n_chunks: int, chunk: int = 100) -> dict[bool, float]:
    """CPU seconds per task of the worker's path, with (True) and without the store,
    chunks of ``chunk`` tasks alternating (run in this process, warm model cache)."""
    import tempfile

    from cdyn.engine.batch.plan import make_plan
    from cdyn.engine.batch.store import finish_chunk
    from cdyn.engine.batch.tasks import make_tasks
    from cdyn.engine.batch.worker import execute_task
    from cdyn.engine.spec.document import load_spec

    spec = load_spec(EX01)
    plan = make_plan(spec, grid=["k1=0.5:1.5:40", "k2=-1.5:-0.5:50"], random=None,
                     initial=None, samples=None, seed=None, task=None, saved_seed=None)
    tasks = make_tasks(spec, plan, {}, {"t_end": 10.0})
    spent = {True: 0.0, False: 0.0}
    counted = {True: 0, False: 0}
    with tempfile.TemporaryDirectory() as folder:
        for t in tasks[:10]:  # derive the model, load the library
            execute_task(t, folder, False, True)
        finish_chunk([], folder, False, True)
        for k in range(2 * n_chunks):
            store = k % 2 == 0
            part = tasks[10 + k * chunk:10 + (k + 1) * chunk]
            started = time.process_time()
            results = [(execute_task(t, folder, False, store), None) for t in part]
            finish_chunk(results, folder, False, store)
            spent[store] += time.process_time() - started
            counted[store] += len(part)
    return {mode: spent[mode] / counted[mode] for mode in spent}


def rows(bench) -> None:
    """The store rows (see the module docstring) on ``bench`` (bench.py's Bench)."""
    quick = bool(getattr(bench, "quick", False))
    grid = GRID[quick]
    n_tasks = grid[0] * grid[1]
    env = dict(os.environ, CDYN_CACHE_DIR=str(bench.cache()))
    subprocess.run([CDYN, "run", str(EX01), "--t-end", "10", "-o",
                    str(bench.work / "store-warm.h5"), "--quiet"], env=env, check=True,
                   capture_output=True)  # compile once: the sweeps find the library
    print(f"Sweep store: Example 1, t_end 10, {n_tasks} tasks, {WORKERS} workers, --store "
          "against --summary-only (interleaved)")
    stored, bare = [], []
    for _ in range(1 if quick else bench.repeats):
        stored.append(_sweep(bench.work / "sweep-store", env, grid, "--store"))
        bare.append(_sweep(bench.work / "sweep-bare", env, grid, "--summary-only"))
    load = os.getloadavg()[0]
    rate = statistics.median(r[1] for r in stored)
    base = statistics.median(r[1] for r in bare)
    bench.row(f"sweep ex01 {n_tasks} tasks --store, 2 workers", rate, "1/s", ">= 200",
              rate >= 200, f"--summary-only {base:.0f} tasks/s in the same run; load "
              f"{load:.1f}")
    bench.row("sweep ex01: --store / --summary-only tasks/s", rate / base, "", ">= 0.8",
              rate / base >= 0.8, f"{rate:.0f} vs {base:.0f} tasks/s; load {load:.1f}")
    ok, note = _open(bench.work / "sweep-store", n_tasks)
    bench.row("sweep ex01 store opened as one xarray Dataset", 1.0 if ok else 0.0, "",
              "opens", ok, note)
    saved = os.environ.get("CDYN_CACHE_DIR")
    os.environ["CDYN_CACHE_DIR"] = env["CDYN_CACHE_DIR"]  # the library compiled above
    try:
        cpu = _cpu_per_task(2 if quick else 5)
    finally:
        if saved is None:
            os.environ.pop("CDYN_CACHE_DIR")
        else:
            os.environ["CDYN_CACHE_DIR"] = saved
    bench.row("ex01 task CPU, --store / no trajectories", cpu[True] / cpu[False], "",
              "<= 1.1", cpu[True] / cpu[False] <= 1.1,
              f"{1e3 * cpu[True]:.2f} vs {1e3 * cpu[False]:.2f} ms CPU per task, one "
              "process, chunks of 100 interleaved (part write included)")
    files = _sweep(bench.work / "sweep-files", env, GRID[True], None)
    bench.row(f"sweep ex01 {GRID[True][0] * GRID[True][1]} tasks, a file per task", files[1],
              "1/s", "", None, f"the default layout, for scale; load {os.getloadavg()[0]:.1f}")
    bench.figures["sweep_store"] = {"tasks": n_tasks, "store": stored, "summary_only": bare,
                                    "files_500": files, "cpu_per_task": cpu, "load": load}
