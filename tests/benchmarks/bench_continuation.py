"""Benchmark row: the spinning hoop's bifurcation diagram by continuation against a sweep
of `cdyn equilibria` at the same resolution.

`cdyn continue specs/stability/spinning_hoop.yaml --param Omega2=0:20` (default step
20/200: about 200 points per branch, every branch and the pitchfork located) against
`cdyn equilibria` at 200 values of Omega2 on the same range (the stability map's way: a
verdict per cell, no branch followed, the pitchfork known only to within a cell). Both
in-process, after one warm-up of each (sympy's caches filled); wall-clock times.

    python tests/benchmarks/bench_continuation.py    # the figures alone (or in bench.py,
                                                     # every other section --skip'ped)
"""

from __future__ import annotations

import time
from pathlib import Path

SPEC = Path(__file__).resolve().parents[2] / "specs" / "stability" / "spinning_hoop.yaml"
#: The sweep's resolution (the continuation's default steps across the range).
POINTS = 200
START, STOP = 0.0, 20.0


def measure() -> dict:
    """Seconds of the continuation and of the sweep, and what each found."""
    import cdyn

    cdyn.continuation(SPEC, f"Omega2={START}:{STOP}")  # warm-up
    t0 = time.perf_counter()
    found = cdyn.continuation(SPEC, f"Omega2={START}:{STOP}")
    continuation_s = time.perf_counter() - t0
    values = [START + (STOP - START) * k / (POINTS - 1) for k in range(POINTS)]
    cdyn.equilibria(SPEC, {"Omega2": repr(values[1])})  # warm-up
    t0 = time.perf_counter()
    verdicts = [[s.verdict for s in cdyn.equilibria(SPEC, {"Omega2": repr(v)}).sets]
                for v in values]
    sweep_s = time.perf_counter() - t0
    points = sum(len(b["points"]) for b in found.branches)
    return {"continuation_s": continuation_s, "sweep_s": sweep_s, "points": points,
            "branches": len(found.branches), "sweep_sets": sum(map(len, verdicts)),
            "special_points": found.special_points}


def rows(bench) -> None:
    """The two times and their ratio (see the module docstring)."""
    print("Continuation: the spinning hoop's diagram vs a 200-point equilibria sweep")
    out = measure()
    bench.row("hoop diagram: cdyn continue", out["continuation_s"], "s", "", None,
              f"{out['branches']} branches, {out['points']} points, "
              f"{len(out['special_points'])} special point(s)")
    bench.row("hoop: 200-point cdyn equilibria sweep", out["sweep_s"], "s", "", None,
              f"{out['sweep_sets']} sets in all")
    ratio = out["sweep_s"] / out["continuation_s"]
    bench.row("hoop: sweep / continuation", ratio, "x", "> 1", ratio > 1)
    bench.figures["continuation"] = out


if __name__ == "__main__":
    print(measure())
