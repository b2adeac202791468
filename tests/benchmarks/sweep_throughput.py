"""Throughput of `cdyn sweep` (tasks per second): local process pool against Dask.

Runs whole `cdyn sweep` processes on a small spec (Example 8A, a grid over k1 x k2, each
task a full `cdyn run`: initial data, integration, HDF5 result) into fresh folders, with a
warm compiled-model cache, and reports for each executor:

- the process wall time (start-up, pool/cluster start, all tasks, summary);
- tasks/s over the whole process (what a user waits for);
- tasks/s in steady state: (N2 - N1) / (T2 - T1) from two sweeps of N1 and N2 tasks, which
  removes the fixed cost of starting the workers.

For scale it also times `cdyn run` once per task in a shell loop (one process per task).

    .venv/bin/python tests/benchmarks/sweep_throughput.py [--tasks 64] [--workers 2]
        [--summary-only]

The 2000-task rows of `make bench` (Example 1, t_end = 10, against the target of 200
tasks/s) are in bench_sweep.py.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CDYN = Path(sys.executable).parent / "cdyn"
SPEC = ROOT / "specs" / "paper" / "ex08a_parabola_autonomous.yaml"


def sweep(out: Path, n_tasks: int, workers: int, scheduler: str | None, t_end: float,
          summary_only: bool = False) -> tuple[float, float, int]:
    """(process wall time, driver-reported tasks/s, tasks) of one fresh sweep of ~n_tasks."""
    side = max(1, round(n_tasks ** 0.5))
    other = max(1, n_tasks // side)
    args = [str(CDYN), "sweep", str(SPEC), "--grid", f"k1=-2:2:{side}", "--grid",
            f"k2=-2:2:{other}", "-o", str(out), "--workers", str(workers), "--t-end",
            str(t_end), "--quiet"]
    if scheduler:
        args += ["--scheduler", scheduler]
    if summary_only:
        args.append("--summary-only")
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"sweep failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    rate = float(re.search(r"\(([\d.]+) tasks/s\)", proc.stdout).group(1))
    return wall, rate, side * other


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=64, help="tasks of the larger sweep")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--t-end", type=float, default=20.0)
    parser.add_argument("--serial", type=int, default=4,
                        help="tasks of the one-process-per-task loop (0: skip)")
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--summary-only", action="store_true",
                        help="no task files, only the summary")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="cdyn-sweep-bench-"))
    os.environ.setdefault("CDYN_CACHE_DIR", str(tmp / "cache"))
    subprocess.run([str(CDYN), "run", str(SPEC), "-o", str(tmp / "warm.h5"), "--quiet"],
                   check=True)  # compile once: every figure below is with a warm cache
    print(f"spec {SPEC.relative_to(ROOT)}, t_end {args.t_end:g}, {args.workers} workers, "
          f"{os.cpu_count()} CPUs")
    print(f"{'executor':<22} {'tasks':>5} {'wall s':>8} {'tasks/s':>8} {'steady tasks/s':>15}")
    executors = [("local pool", None)] + ([] if args.no_dask else [("dask LocalCluster",
                                                                    "local")])
    for name, scheduler in executors:
        small = max(4, args.tasks // 4)
        w1, _, n1 = sweep(tmp / "a", small, args.workers, scheduler, args.t_end,
                          args.summary_only)
        w2, r2, n2 = sweep(tmp / "b", args.tasks, args.workers, scheduler, args.t_end,
                           args.summary_only)
        steady = (n2 - n1) / (w2 - w1) if w2 > w1 else float("nan")
        print(f"{name:<22} {n2:>5} {w2:>8.2f} {n2 / w2:>8.2f} {steady:>15.2f}"
              f"   (driver: {r2:.2f} tasks/s; {n1} tasks: {w1:.2f} s)")
    if args.serial:
        started = time.perf_counter()
        for i in range(args.serial):
            subprocess.run([str(CDYN), "run", str(SPEC), "--set", f"k1={i}", "-o",
                            str(tmp / f"s{i}.h5"), "--quiet", "--t-end", str(args.t_end)],
                           check=True)
        wall = time.perf_counter() - started
        print(f"{'cdyn run per task':<22} {args.serial:>5} {wall:>8.2f} "
              f"{args.serial / wall:>8.2f} {'':>15}   (one process per task, serial)")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
