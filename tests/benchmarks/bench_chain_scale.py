"""Benchmark rows: the planar chain from N = 3 to 3000, cdyn beside its peers.

The chain is specs/families/chain.yaml with ``--set N=...`` (n = 2N Cartesian coordinates,
N rigid links; DOP853, formulation auto = projection). For every N, on a warm cache (one
run first fills it):

- cold whole-process wall time of ``cdyn run`` (an empty cache of its own: the family's
  library is built), warm whole-process wall time and its result's ``integrate_s``;
- microseconds per right-hand side: ``stepping_s / nfev`` (the stepping only; it includes
  the projection after each step, spread over the evaluations);
- the peak RSS of the process (``os.wait4``'s ``ru_maxrss``);
- the error at t_end: max over the masses of |position - reference|, the reference a
  tight Pinocchio ABA + scipy DOP853 run in minimal coordinates (rtol 1e-12) up to
  N = PINOCCHIO_MAX_N (Pinocchio's data grows like N^3: it is killed for lack of memory at
  N = 1000 here), above it a tight cdyn run (rtol 1e-12, atol 1e-14);
- the result's ``constraint_solve`` (which path solved A M^-1 A^T);
- with ``--before CDYN``: the same figures from another cdyn (e.g. the main checkout's
  venv, before the envelope solves), skipped above ``--before-max-n``;
- the peers: Pinocchio ABA + scipy DOP853 at the same rtol, MuJoCo RK4 at dt 1e-3, run
  by tests/benchmarks/peers/chain_peers.py in their own environment (``--peer-python``,
  default /work/benchvenv/bin/python; a row says so when it is missing).

The growth of the integration time per step from N = 100 to the largest N is fitted as a
power of N (goal: at most N^1.1), and that of the warm whole run beside it.

    python tests/benchmarks/bench_chain_scale.py --sizes 3,10,30,100,300,1000 \\
        --before /work/main/.venv/bin/cdyn --json /tmp/chain_scale.json
    python tests/benchmarks/bench.py --skip cli,ex01,stiff,cv,chain,drift,wp,rank,sweep,...
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
PEERS = HERE / "peers" / "chain_peers.py"
CDYN = str(Path(sys.executable).with_name("cdyn"))
PEER_PYTHON = "/work/benchvenv/bin/python"
SIZES = (3, 10, 30, 100, 300, 1000, 3000)
RTOL, ATOL, REFERENCE_RTOL = 1e-8, 1e-10, 1e-12
MUJOCO_DT = 1e-3
#: Largest N each peer runs at (Pinocchio: memory; MuJoCo: ~10 s at N = 300, ~N^2).
PINOCCHIO_MAX_N, MUJOCO_MAX_N = 300, 1000
#: The tight cdyn reference above PINOCCHIO_MAX_N.
REFERENCE_ATOL = 1e-14
#: The growth exponent goal of the integration time per step (from N = 100 on).
GROWTH_GOAL = 1.1
#: A process taking longer than this is stopped and its row says so.
TIMEOUT_S = 900.0


def measured(cmd: list[str], env: dict | None = None,
             timeout: float = TIMEOUT_S) -> tuple[float, str]:
    """(wall s, stdout) of one process (raises when it fails or times out)."""
    import time
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        started = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise TimeoutError(f"over {timeout:.0f} s") from None
        wall = time.perf_counter() - started
        out.seek(0), err.seek(0)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {err.read()[-1500:]}")
        return wall, out.read()


def _rss_of(cmd: list[str], env: dict | None, timeout: float) -> tuple[float, float, str]:
    """(wall s, peak RSS MB, stdout) of ``cmd`` run by a fresh Python whose only child it
    is (RUSAGE_CHILDREN's maximum is then this process's)."""
    helper = ("import json, resource, subprocess, sys, time\n"
              "cmd = json.loads(sys.argv[1]); t = time.perf_counter()\n"
              "p = subprocess.run(cmd, capture_output=True, text=True)\n"
              "w = time.perf_counter() - t\n"
              "r = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
              "sys.stderr.write(p.stderr[-1500:])\n"
              "print(json.dumps([p.returncode, w, r, p.stdout]))\n")
    _, text = measured([sys.executable, "-c", helper, json.dumps(cmd)], env, timeout)
    code, wall, rss, stdout = json.loads(text)
    if code != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {code}")
    return wall, rss, stdout


def cdyn_figures(cdyn: str, N: int, t_end: float, work: Path, cache: Path,
                 rtol: float = RTOL, atol: float = ATOL) -> dict:
    """One warm run of the chain at N by the cdyn executable ``cdyn``."""
    out = work / f"chain{N}.h5"
    cmd = [cdyn, "run", str(CHAIN), "--set", f"N={N}", "--t-end", str(t_end),
           "--rtol", str(rtol), "--atol", str(atol), "-o", str(out), "--json", "-q"]
    # cold: an empty cache of this N's own (one family library serves every N, so a cache
    # shared across N would be warm from the second N on); it is then warm
    cache = cache / f"N{N}-rtol{rtol:g}"
    env = dict(os.environ, CDYN_CACHE_DIR=str(cache))
    cold, _ = measured(cmd, env)
    wall, rss, stdout = _rss_of(cmd, env, TIMEOUT_S)
    solver = json.loads(stdout)["solver"]
    import h5py  # cdyn's venv has it (the bench runs there)
    with h5py.File(out) as f:
        q_end = np.asarray(f["q"][-1])
    return {"cold_s": cold, "wall_s": wall, "rss_mb": rss, "integrate_s": solver["integrate_s"],
            "stepping_s": solver["stepping_s"], "nfev": solver["nfev"],
            "steps": solver["n_steps"], "us_per_rhs": 1e6 * solver["stepping_s"]
            / max(solver["nfev"], 1), "constraint_solve": solver.get("constraint_solve"),
            "q": q_end}


def peer(python: str, name: str, N: int, t_end: float, setting: float) -> dict:
    wall, rss, stdout = _rss_of([python, str(PEERS), name, str(N), str(t_end), str(setting)],
                                None, TIMEOUT_S)
    fig = json.loads(stdout)
    fig.update(wall_s=wall, rss_mb=rss, q=np.asarray(fig["q"]))
    fig["us_per_rhs"] = 1e6 * fig["integrate_s"] / max(fig["nfev"], 1)
    return fig


def growth(figs: dict, key: str = "per_step_s") -> float | None:
    """The exponent p of key ~ N^p between N = 100 (or the smallest N >= 100) and the
    largest N measured."""
    sizes = sorted(N for N, f in figs.items() if N >= 100 and f.get(key))
    if len(sizes) < 2:
        return None
    a, b = sizes[0], sizes[-1]
    return math.log(figs[b][key] / figs[a][key]) / math.log(b / a)


def reference(N: int, t_end: float, have_peers: bool, peer_python: str, work: Path,
              report) -> dict | None:
    """The positions at t_end of a tight run (see the module docstring), or None."""
    try:
        if have_peers and N <= PINOCCHIO_MAX_N:
            return {**peer(peer_python, "pinocchio", N, t_end, REFERENCE_RTOL),
                    "kind": "pinocchio rtol 1e-12"}
        return {**cdyn_figures(CDYN, N, t_end, work, work / "cache-after", REFERENCE_RTOL,
                               REFERENCE_ATOL), "kind": "cdyn rtol 1e-12"}
    except (TimeoutError, RuntimeError) as exc:
        report(f"chain N={N} reference", math.nan, "", "", f"not run: {exc}")
        return None


def run(sizes, t_end: float, before: str | None, before_max_n: int, peer_python: str,
        report, json_path: str | None = None) -> dict:
    have_peers = Path(peer_python).exists()
    if not have_peers:
        report(f"chain scale: no peer environment at {peer_python}: peer rows skipped",
               math.nan, "", "")
    figures: dict = {"after": {}, "before": {}, "pinocchio": {}, "mujoco": {}}
    with tempfile.TemporaryDirectory(prefix="chain-scale-") as tmp:
        work = Path(tmp)
        for N in sizes:
            ref = reference(N, t_end, have_peers, peer_python, work, report)
            sides = [("after", CDYN)] + ([("before", before)] if before and
                                         N <= before_max_n else [])
            for side, exe in sides:
                try:
                    fig = cdyn_figures(exe, N, t_end, work, work / f"cache-{side}")
                except (TimeoutError, RuntimeError) as exc:
                    report(f"chain N={N} cdyn {side}", math.nan, "s", "", f"not run: {exc}")
                    continue
                _finish(fig, ref)
                fig["reference"] = ref["kind"] if ref else None
                figures[side][N] = fig
                report(f"chain N={N} cdyn {side}: integration", fig["integrate_s"], "s", "",
                       f"cold whole run {fig['cold_s']:.2f} s, "
                       f"warm whole run {fig['wall_s']:.2f} s, {fig['us_per_rhs']:.1f} "
                       f"us/RHS, {fig['steps']} steps, RSS {fig['rss_mb']:.0f} MB, error "
                       f"{fig.get('error', math.nan):.2e}, {fig['constraint_solve']}")
            if not have_peers:
                continue
            for name, setting, largest in (("pinocchio", RTOL, PINOCCHIO_MAX_N),
                                           ("mujoco", MUJOCO_DT, MUJOCO_MAX_N)):
                if N > largest:
                    continue
                try:
                    fig = peer(peer_python, name, N, t_end, setting)
                except (TimeoutError, RuntimeError) as exc:
                    report(f"chain N={N} {name}", math.nan, "s", "", f"not run: {exc}")
                    continue
                _finish(fig, ref)
                figures[name][N] = fig
                report(f"chain N={N} {name}: integration", fig["integrate_s"], "s", "",
                       f"whole run {fig['wall_s']:.2f} s, {fig['us_per_rhs']:.1f} us/RHS, "
                       f"{fig['steps']} steps, RSS {fig['rss_mb']:.0f} MB, error "
                       f"{fig.get('error', math.nan):.2e}")
            if json_path:  # after every N: a long run keeps what it measured
                Path(json_path).write_text(json.dumps(_plain(figures), indent=2, default=str))
    for side in ("after", "before"):
        p = growth(figures[side])
        if p is not None:
            report(f"chain cdyn {side}: integration per step ~ N^p", p, "", f"p <= "
                   f"{GROWTH_GOAL}", f"from N = 100 to {max(figures[side])}",
                   ok=p <= GROWTH_GOAL if side == "after" else None)
        # the warm whole process too: the post-run work (residual tolerances, audits)
        # once grew like m n per sample, which the per-step figure does not see
        p = growth(figures[side], "wall_s")
        if p is not None:
            report(f"chain cdyn {side}: warm whole run ~ N^p", p, "", "",
                   f"from N = 100 to {max(figures[side])}")
    return _plain(figures)


def _plain(figures: dict) -> dict:
    """The figures without the position arrays."""
    return {side: {N: {k: v for k, v in fig.items() if k != "q"} for N, fig in figs.items()}
            for side, figs in figures.items()}


def _finish(fig: dict, ref: dict | None) -> None:
    fig["per_step_s"] = fig["integrate_s"] / max(fig["steps"], 1)
    if ref is not None:
        fig["error"] = float(np.max(np.abs(fig["q"] - ref["q"])))


def markdown(figures: dict) -> str:
    """The figures as docs/performance.md's table (one row per N and code)."""
    lines = ["| N | code | cold whole run | warm whole run | integration | steps | µs per RHS "
             "| RSS | error at t_end | A M⁻¹Aᵀ solves |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    sizes = sorted({int(N) for figs in figures.values() for N in figs})
    names = {"after": "cdyn (envelope)", "before": "cdyn before", "pinocchio":
             "Pinocchio ABA + DOP853", "mujoco": "MuJoCo RK4 dt 1e-3"}
    for N in sizes:
        for side, label in names.items():
            fig = figures[side].get(N) or figures[side].get(str(N))
            if not fig:
                continue
            solve = (fig.get("constraint_solve") or "").split(" (")[0] or "—"
            cold = f"{fig['cold_s']:.2f} s" if "cold_s" in fig else "—"
            lines.append(f"| {N} | {label} | {cold} | {fig['wall_s']:.2f} s | "
                         f"{fig['integrate_s']:.4g} s"
                         f" | {fig['steps']} | {fig['us_per_rhs']:.1f} | "
                         f"{fig['rss_mb']:.0f} MB | {fig.get('error', math.nan):.1e} | "
                         f"{solve if side in ('after', 'before') else '—'} |")
    return "\n".join(lines)


def rows(bench) -> None:
    """bench.py's section: the sizes of ``bench.chain_scale_sizes`` (default: SIZES up to
    300 with --quick, else SIZES); the before side only when bench.chain_scale_before."""
    print("Chain scale: cdyn (warm) beside Pinocchio + DOP853 and MuJoCo RK4")
    sizes = getattr(bench, "chain_scale_sizes", None) or (
        [s for s in SIZES if s <= 100] if getattr(bench, "quick", False) else SIZES)

    def report(name, value, unit, target, note="", ok=None):
        bench.row(name, value, unit, target, ok, note)

    bench.figures["chain_scale"] = run(sizes, 1.0, getattr(bench, "chain_scale_before", None),
                                       300, PEER_PYTHON, report)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--before", default=None, help="another cdyn executable to compare")
    ap.add_argument("--before-max-n", type=int, default=300)
    ap.add_argument("--peer-python", default=PEER_PYTHON)
    ap.add_argument("--json", default=None)
    ap.add_argument("--markdown", default=None,
                    help="print the table of a --json file written before, and exit")
    args = ap.parse_args(argv)
    if args.markdown:
        print(markdown(json.loads(Path(args.markdown).read_text())))
        return 0

    def report(name, value, unit, target, note="", ok=None):
        mark = "" if ok is None else ("PASS" if ok else "MISS")
        print(f"  {name:<52} {value:>10.4g} {unit:<3} {target:<10} {mark:<4} {note}",
              flush=True)

    figures = run([int(s) for s in args.sizes.split(",")], args.t_end, args.before,
                  args.before_max_n, args.peer_python, report, args.json)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
