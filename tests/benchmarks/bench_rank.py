"""Benchmark rows: dependent constraint sets and RK45 on the compiled backend.

Dependent sets (rank A < m at the start) used to run on the Python backend only; they now
run in C at the calibrated rank (engine/compiled/csrc/uk_rank.c), and `--method RK45`
runs in C too (csrc/uk_rk45.c). Each row is the median over ``bench.repeats`` cdyn
processes of the result's ``integrate_s`` (integration and its checks, no setup), the two
backends interleaved in the same session on a warm cache:

- the parallelogram linkage with an implied crank (specs/stiff/redundant_parallelogram.yaml,
  t in [0, 10], DOP853, rtol 1e-10, formulation auto = projection);
- the driven slider-crank with its rod length twice (specs/stiff/redundant_slider_crank.yaml,
  the same settings);
- the parallelogram with --method RK45.

    python tests/benchmarks/bench.py --skip cli,ex01,stiff,cv,chain,drift   # these rows only
"""

from __future__ import annotations

import os
import statistics
from pathlib import Path

STIFF = Path(__file__).resolve().parents[2] / "specs" / "stiff"
CASES = (("parallelogram", STIFF / "redundant_parallelogram.yaml", ()),
         ("slider-crank", STIFF / "redundant_slider_crank.yaml", ()),
         ("parallelogram RK45", STIFF / "redundant_parallelogram.yaml", ("--method", "RK45")))


def rows(bench) -> None:
    """Python vs compiled integration time of each case (see the module docstring)."""
    print("Dependent constraint sets and RK45: integration, python vs compiled (warm cache)")
    figures = {}
    for name, spec, extra in CASES:
        cache = bench.cache()
        for backend in ("python", "compiled"):  # fill the cache, build the library
            bench.cdyn_run(spec, cache, *extra, "--backend", backend)
        runs = {"python": [], "compiled": []}
        for _ in range(bench.repeats):
            for backend in runs:
                runs[backend].append(bench.cdyn_run(spec, cache, *extra, "--backend",
                                                    backend))
        fig = {}
        for backend, rs in runs.items():
            integrate = statistics.median(s["solver"]["integrate_s"] for _, s in rs)
            wall = statistics.median(w for w, _ in rs)
            solver = rs[-1][1]["solver"]
            bench.row(f"{name} {backend}: integration", integrate, "s", "", None,
                      f"whole run {wall:.3f} s, {solver['n_steps']} steps, rank "
                      f"{solver['rank_A_initial']} of m = {solver['m']}, "
                      f"{solver['backend_note'].split(' (')[0]}")
            fig[backend] = {"integrate_s": integrate, "wall_s": wall,
                            "steps": solver["n_steps"]}
        fig["ratio"] = fig["python"]["integrate_s"] / fig["compiled"]["integrate_s"]
        load = os.getloadavg()[0]
        bench.row(f"{name}: python / compiled", fig["ratio"], "x", "", None,
                  f"load average {load:.2f}")
        fig["load_average"] = load
        figures[name] = fig
    bench.figures["rank"] = figures
