"""Sweep throughput rows of `make bench`: Example 1 at t_end = 10 over a k1 x k2 grid of
2000 tasks (500 with --quick), 2 workers, ``--summary-only``, whole `cdyn sweep` processes
with a warm compiled-model cache.

- tasks/s of the local pool, as the sweep's own table reports it (executed tasks over the
  driver's elapsed time: pool start, warm-up, every task, the summary); target >= 200;
- Dask LocalCluster wall time over the local pool's, the same sweep, runs interleaved;
  target <= 1.5.

The note of each row gives the median task time the workers measured (cost.wall_s and
cost.cpu_s of the summary) and the load average: on a loaded machine every figure is
slower (wall_s far above cpu_s says the workers waited for a core), and the ratio is the
one to read.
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

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
CDYN = str(Path(sys.executable).with_name("cdyn"))
EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
#: k1 values x k2 values of the grid (2000 and 500 tasks).
GRID = {False: (40, 50), True: (20, 25)}
WORKERS = 2


def _sweep(out: Path, env: dict, quick: bool, scheduler: str | None) -> tuple:
    """(process wall time, the table's tasks/s, median task wall time, median task CPU
    time) of one fresh sweep."""
    n1, n2 = GRID[quick]
    args = [CDYN, "sweep", str(EX01), "--grid", f"k1=0.5:1.5:{n1}", "--grid",
            f"k2=-1.5:-0.5:{n2}", "--t-end", "10", "-o", str(out), "--workers",
            str(WORKERS), "--summary-only", "--quiet"]
    if scheduler:
        args += ["--scheduler", scheduler]
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=3600)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise RuntimeError(f"sweep failed ({proc.returncode}): {proc.stdout}{proc.stderr}")
    rate = float(re.search(r"\(([\d.]+) tasks/s\)", proc.stdout).group(1))
    with h5py.File(out / "summary.h5", "r") as f:
        task_s = float(np.median(f["cost/wall_s"][()]))
        cpu_s = float(np.median(f["cost/cpu_s"][()]))
    return wall, rate, task_s, cpu_s


def rows(bench) -> None:
    """The sweep rows (see the module docstring) on ``bench`` (bench.py's Bench)."""
    quick = bool(getattr(bench, "quick", False))
    n_tasks = GRID[quick][0] * GRID[quick][1]
    env = dict(os.environ, CDYN_CACHE_DIR=str(bench.cache()))
    subprocess.run([CDYN, "run", str(EX01), "--t-end", "10", "-o",
                    str(bench.work / "sweep-warm.h5"), "--quiet"], env=env, check=True,
                   capture_output=True)  # compile once: the sweeps find the library
    print(f"Sweeps: Example 1, t_end 10, {n_tasks} tasks, {WORKERS} workers, "
          "--summary-only (local pool and Dask LocalCluster interleaved)")
    local, dask = [], []
    for _ in range(1 if quick else bench.repeats):
        local.append(_sweep(bench.work / "sweep-local", env, quick, None))
        dask.append(_sweep(bench.work / "sweep-dask", env, quick, "local"))
    load = os.getloadavg()[0]
    rate = statistics.median(r[1] for r in local)
    task_ms = 1e3 * statistics.median(r[2] for r in local)
    cpu_ms = 1e3 * statistics.median(r[3] for r in local)
    bench.row(f"sweep ex01 {n_tasks} tasks, 2 workers", rate, "1/s", ">= 200", rate >= 200,
              f"median task {task_ms:.1f} ms wall, {cpu_ms:.2f} ms CPU in the workers; "
              f"load {load:.1f}")
    ratio = statistics.median(d[0] for d in dask) / statistics.median(r[0] for r in local)
    bench.row("sweep ex01: Dask / local pool wall", ratio, "", "<= 1.5", ratio <= 1.5,
              f"{statistics.median(d[0] for d in dask):.1f} s vs "
              f"{statistics.median(r[0] for r in local):.1f} s; load {load:.1f}")
    bench.figures["sweep"] = {"tasks": n_tasks, "local": local, "dask": dask, "load": load}
