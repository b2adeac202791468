"""Benchmark rows: the stiff spring chain, cdyn's Radau against CVODES, both in process.

The family is specs/families/spring_chain.yaml (N unit masses hanging from a pivot, each
link a stiff spring with a strong dashpot: no constraints, n = 2N), at N = 30 and 300,
t_end = 1. For every N:

- the reference: CVODES (CasADi, sparse LU) at rtol 1e-12, atol 1e-14. Its own error is
  a few 1e-10 (at N = 30 it differs from CVODES at rtol 1e-13 by 4.8e-10, and from cdyn's
  Radau at rtol 1e-12 by 2.3e-10), so errors below ~1e-9 are not resolved by it;
- cdyn: ``cdyn.run(...)`` (the Python API), Radau at rtol 1e-5 and at the spec's 1e-6
  (atol = rtol / 100), in this process, the library warm (a first run fills the cache
  and loads it): the result's ``integrate_s`` (best of REPEATS runs), its Newton path
  (``newton_solve``: csrc/uk_banded.c's banded Schur complement above a few masses) and
  the error at t_end: max over the masses of |position - reference|. At rtol 1e-6 its
  error (~5e-10) is at the reference's, so the matched-error row of record is rtol 1e-5
  (error ~8e-9);
- CVODES (BDF, Newton with CasADi's AD Jacobian), the model written in CasADi symbols
  (tests/benchmarks/peers/spring_chain_cvodes.py), in process in the benchmark
  environment (/work/benchvenv: casadi is no cdyn dependency), with each linear solver
  CasADi offers for it: ``lapacklu`` (dense; up to DENSE_MAX_N) and ``csparse`` (sparse
  LU, which keeps the band) and ``qr`` (CasADi's sparse QR, its default). At matched
  error: the loosest tolerance of a ladder (rtol 1e-6 times 10^(-j/2), atol/rtol kept)
  whose error is no larger than cdyn's; its integration time is that of the integrator's
  call alone (built before, best of REPEATS calls).

Goal: cdyn's integration time <= 1 x the fastest CVODES at matched error.

    python tests/benchmarks/bench_stiff_family.py [--sizes 30,300] [--json out.json]
    python tests/benchmarks/bench.py   # section stiff_family (--skip stiff_family: not)
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SPEC = ROOT / "specs" / "families" / "spring_chain.yaml"
PEER = HERE / "peers" / "spring_chain_cvodes.py"
PEER_PYTHON = "/work/benchvenv/bin/python"
SIZES = (30, 300)
T_END = 1.0
#: The spec's tolerances (its `simulate` section) and the reference's.
RTOL, ATOL, REFERENCE_RTOL, REFERENCE_ATOL = 1e-6, 1e-8, 1e-12, 1e-14
#: cdyn's tolerances (atol = rtol * ATOL / RTOL), the first the row of record.
CDYN_RTOLS = (1e-5, 1e-6)
#: CVODES's tolerance ladder: RTOL times 10**(-j/2) (atol keeps its ratio to rtol), from
#: 1e-5 to 1e-12.
LADDER = [j / 2 for j in range(-2, 13)]
#: CasADi's linear solvers for CVODES, and the largest N the dense one runs at (its LU of
#: 4N x 4N takes ~1.5 s of integration at N = 30 already).
SOLVERS, DENSE_MAX_N = ("lapacklu", "csparse", "qr"), 30
REPEATS = 3
TIMEOUT_S = 900.0


def cvodes(python: str, N: int, rtol: float, atol: float, solver: str,
           repeats: int = REPEATS) -> dict:
    proc = subprocess.run([python, str(PEER), str(N), repr(T_END), repr(rtol), repr(atol),
                           solver, str(repeats)], capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    if proc.returncode != 0:
        raise RuntimeError(f"CVODES ({solver}) failed: {proc.stderr[-1500:]}")
    out = json.loads(proc.stdout)
    out["q"] = np.asarray(out["q"])
    return out


def cdyn_figures(N: int, rtol: float) -> dict:
    """cdyn.run at rtol (atol = rtol * ATOL / RTOL), warm, in this process."""
    import cdyn

    overrides = {"N": N}
    cdyn.run(SPEC, overrides=overrides)  # fills the cache, loads the library
    best = None
    for _ in range(REPEATS):
        result = cdyn.run(SPEC, overrides=overrides, rtol=rtol, atol=rtol * ATOL / RTOL)
        if result.status != "ok":
            raise RuntimeError(f"cdyn: {result.message}")
        if best is None or result.solver["integrate_s"] < best.solver["integrate_s"]:
            best = result
    s = best.solver
    return {"integrate_s": s["integrate_s"], "stepping_s": s["stepping_s"],
            "n_steps": s["n_steps"], "nfev": s["nfev"], "njev": s["njev"], "nlu": s["nlu"],
            "newton_solve": s["newton_solve"], "q": np.asarray(best.q[-1])}


def error(q: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(q - ref)))


def matched(python: str, N: int, solver: str, target: float) -> dict:
    """CVODES with ``solver`` at the loosest ladder tolerance whose error <= target (the
    tightest one when none is), its time the best of REPEATS calls."""
    last = None
    for j in LADDER:
        rtol = RTOL * 10.0 ** (-j)
        if (N, solver, rtol) not in _LADDER_RUNS:
            fig = cvodes(python, N, rtol, rtol * ATOL / RTOL, solver, repeats=1)
            fig.update(rtol=rtol, error=error(fig["q"], REF[N]))
            _LADDER_RUNS[N, solver, rtol] = fig
        last = dict(_LADDER_RUNS[N, solver, rtol])
        if last["error"] <= target:
            break
    timed = cvodes(python, N, last["rtol"], last["rtol"] * ATOL / RTOL, solver)
    last["integrate_s"] = timed["integrate_s"]
    last["matched"] = last["error"] <= target
    return last


#: The reference positions at t_end, by N (filled by run()), and the ladder's runs.
REF: dict[int, np.ndarray] = {}
_LADDER_RUNS: dict = {}


def run(sizes, python: str, report) -> dict:
    figures: dict = {}
    if not Path(python).exists():
        report(f"stiff family: no peer environment at {python}: skipped", math.nan, "", "")
        return figures
    for N in sizes:
        ref = cvodes(python, N, REFERENCE_RTOL, REFERENCE_ATOL, "csparse", repeats=1)
        REF[N] = ref["q"]
        figures[N] = {}
        for k, rtol in enumerate(CDYN_RTOLS):
            figures[N][f"rtol {rtol:g}"] = _compare(python, N, rtol, k == 0, report)
    return _plain(figures)


def _compare(python: str, N: int, rtol: float, of_record: bool, report) -> dict:
    """cdyn at rtol and each CVODES linear solver at matched error; the ratio row."""
    mine = cdyn_figures(N, rtol)
    mine["error"] = error(mine["q"], REF[N])
    fig = {"cdyn": mine}
    label = f"spring chain N={N} rtol {rtol:g}"
    report(f"{label} cdyn Radau: integration", mine["integrate_s"], "s", "",
           f"{mine['n_steps']} steps, {mine['nfev']} RHS, {mine['njev']} Jacobians, "
           f"{mine['nlu']} LUs, error {mine['error']:.2e}, {mine['newton_solve']}")
    best = None
    for solver in SOLVERS:
        if solver == "lapacklu" and N > DENSE_MAX_N:
            report(f"{label} CVODES {solver}", math.nan, "s", "",
                   f"not run above N = {DENSE_MAX_N} (dense LU of 4N x 4N)")
            continue
        try:
            peer = matched(python, N, solver, mine["error"])
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            report(f"{label} CVODES {solver}", math.nan, "s", "", f"not run: {exc}")
            continue
        fig[solver] = peer
        report(f"{label} CVODES {solver}: integration", peer["integrate_s"], "s", "",
               f"rtol {peer['rtol']:.1e}, {peer['n_steps']} steps, {peer['nfev']} RHS, "
               f"error {peer['error']:.2e}"
               + ("" if peer["matched"] else " (no ladder tolerance matched cdyn)"))
        if best is None or peer["integrate_s"] < best[1]["integrate_s"]:
            best = (solver, peer)
    if best is not None:
        ratio = mine["integrate_s"] / best[1]["integrate_s"]
        fig["ratio"] = ratio
        report(f"{label}: cdyn / CVODES ({best[0]})", ratio, "x", "<= 1",
               "integration time at matched error, both in process"
               + ("" if of_record else " (error at the reference's own)"),
               ok=ratio <= 1.0 if of_record else None)
    return fig


def _plain(figures):
    """The figures without the state arrays."""
    if isinstance(figures, dict):
        return {k: _plain(v) for k, v in figures.items() if k != "q"}
    return figures


def rows(bench) -> None:
    """bench.py's section (N = 30 only with --quick)."""
    print("Stiff spring chain: cdyn Radau (banded Newton) against CVODES, in process")
    sizes = SIZES[:1] if getattr(bench, "quick", False) else SIZES

    def report(name, value, unit, target, note="", ok=None):
        bench.row(name, value, unit, target, ok, note)

    bench.figures["stiff_family"] = run(sizes, PEER_PYTHON, report)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--peer-python", default=PEER_PYTHON)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    def report(name, value, unit, target, note="", ok=None):
        mark = "" if ok is None else ("PASS" if ok else "MISS")
        print(f"  {name:<52} {value:>10.4g} {unit:<3} {target:<6} {mark:<4} {note}",
              flush=True)

    figures = run([int(s) for s in args.sizes.split(",")], args.peer_python, report)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
