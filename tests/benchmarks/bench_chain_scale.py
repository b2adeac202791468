"""Benchmark rows: the planar chain from N = 3 to 3000, cdyn beside its peers at equal error.

The chain is specs/families/chain.yaml with ``--set N=...`` (n = 2N Cartesian coordinates,
N rigid links; DOP853, formulation auto = projection), t in [0, T_END]. For every N:

- **cdyn** at the spec's rtol 1e-8, atol 1e-10: the cold whole-process wall time of
  ``cdyn run`` (an empty cache of its own: the family's one library is built), the warm
  whole-process wall time, its ``integrate_s``, µs per right-hand side
  (``stepping_s / nfev``: the stepping only, with the projections after each step spread
  over the evaluations), the peak RSS (``os.wait4``'s ``ru_maxrss``);
- **the peers** (tests/benchmarks/peers/chain_peers.py, in their own environment
  ``--peer-python``, never cdyn's): Pinocchio ABA + scipy DOP853 in joint angles at rtol
  1e-8 (atol 1e-10) where its Data fits in memory (it holds four nv^3 tensors: 32 GB at
  N = 1000; the row says so), MuJoCo RK4 at dt 1e-3 built with mjSpec (where the steps to
  T_END would take over ``--mujoco-budget`` s, fewer are timed and the time to T_END is
  reported as projected);
- **the error at T_END**: max over the masses of |position - reference|. The reference is
  independent of cdyn where it fits: Pinocchio at rtol 1e-12 (atol 1e-14); above, a tight
  cdyn run (rtol 1e-12, atol 1e-14). Its own accuracy is the difference to the same code at
  rtol 1e-13 (atol 1e-15); where both exist, the tight cdyn run is compared to Pinocchio's
  (the cross-check that makes the cdyn reference of the larger N credible);
- **equal error**: cdyn over a ladder rtol 1e-8 ... 1e-12 in half decades (atol = rtol /
  100), loose to tight, stopping at the first rung whose error is <= Pinocchio's at its
  rtol 1e-8; that rung's warm whole run and integration beside Pinocchio's, with the
  verdict (ahead / behind, the ratio Pinocchio / cdyn). A second ladder makes the control
  absolute (rtol 1e-13, atol 1e-8 ... 1e-12: every coordinate to about atol, whatever its
  size; docs/spec-reference.md, "How the error control treats coordinates whose size
  grows with N"). The reverse: Pinocchio's loosest
  rtol (1e-8 up to 1e-5) whose error stays within cdyn's at rtol 1e-8.

The growth of cdyn's integration time per step from N = 100 to the largest N is fitted as a
power of N (goal: at most N^1.1), and that of the warm whole run beside it. Both are
wall-clock times: on a loaded machine a run longer than a time slice is inflated by the
load and a short one is not, which biases the exponent upward; the whole process's CPU
time (``cpu_s``, user + system) is in the JSON beside it.

Short runs (warm under ``SHORT_S``) are the best of ``--repeats``; every process has a
timeout (``--timeout``). The JSON (``--json FILE``) is merged per N and rewritten after
each N, so a run can be resumed or extended with ``--sizes``; ``--no-peers`` measures the
cdyn rows only, and ``--peers-json FILE`` reuses the peer rows and the Pinocchio
reference (with its positions) measured before:

    python tests/benchmarks/bench_chain_scale.py --json /tmp/chain.json     # everything
    python tests/benchmarks/bench_chain_scale.py --sizes 1000,3000 --json /tmp/chain.json
    python tests/benchmarks/bench_chain_scale.py --peers-json /tmp/chain.json \\
        --json /tmp/chain-after.json                                     # cdyn rows only
    python tests/benchmarks/bench_chain_scale.py --markdown /tmp/chain.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import chain_scale_report as report_  # noqa: E402  (a sibling module, not a package)

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
PEERS = HERE / "peers" / "chain_peers.py"
CDYN = str(Path(sys.executable).with_name("cdyn"))
PEER_PYTHON = "/work/benchvenv/bin/python"
SIZES = (3, 10, 30, 100, 300, 1000, 3000)
RTOL, ATOL = report_.RTOL, report_.ATOL
#: The reference and its self-check (rtol, atol).
REFERENCE, REFERENCE_CHECK = (1e-12, 1e-14), (1e-13, 1e-15)
MUJOCO_DT = 1e-3
#: MuJoCo's timed stepping is cut to about this many seconds (then projected to T_END).
MUJOCO_BUDGET_S = 60.0
#: Pinocchio runs when its Data (4 nv^3 doubles) takes at most this share of MemAvailable
#: (the machine is shared).
PINOCCHIO_MEMORY_SHARE = 0.5
#: A warm run shorter than this is repeated and the best taken.
SHORT_S = 30.0
#: A process taking longer than this is stopped and its row says so.
TIMEOUT_S = 900.0


def measured(cmd: list[str], env: dict | None = None,
             timeout: float = TIMEOUT_S) -> tuple[float, float, str, float]:
    """(wall s, peak RSS MB, stdout, CPU s: user + system) of one process; raises
    RuntimeError when it fails, TimeoutError when it is stopped after ``timeout`` s."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        started = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env)
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        wall = time.perf_counter() - started
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        if proc.returncode != 0:
            if wall >= timeout:
                raise TimeoutError(f"over {timeout:.0f} s")
            # the last two lines: a Python traceback's exception and its detail
            tail = " ".join(err.read().strip().splitlines()[-2:])
            raise RuntimeError(f"exit {proc.returncode}: {tail[-400:]}")
        return wall, usage.ru_maxrss / 1024, out.read(), usage.ru_utime + usage.ru_stime


class Runner:
    """The processes of one bench run: cdyn's (warm cache shared by every N: the family
    has one library) and the peers'."""

    def __init__(self, work: Path, t_end: float, repeats: int, timeout: float,
                 peer_python: str | None, mujoco_budget: float, log):
        self.work, self.t_end, self.repeats, self.timeout = work, t_end, repeats, timeout
        self.peer_python, self.mujoco_budget, self.log = peer_python, mujoco_budget, log
        self.warm_cache = work / "cache-warm"

    def cdyn(self, N: int, rtol: float, atol: float, cold: bool = False,
             exe: str = CDYN, best_of: bool = True, t_end: float | None = None) -> dict:
        """One setting of cdyn at N: warm (best of repeats when short), with the cold
        whole process first when ``cold``; the positions at t_end as ``q``."""
        out = self.work / f"chain{N}.h5"
        cmd = [exe, "run", str(CHAIN), "--set", f"N={N}", "--t-end", str(t_end or self.t_end),
               "--rtol", str(rtol), "--atol", str(atol), "-o", str(out), "--json", "-q"]
        fig: dict = {"rtol": rtol, "atol": atol}
        # one warm cache per executable (the family's library serves every N)
        side = "main" if exe == CDYN else f"other-{abs(hash(exe))}"
        warm_env = dict(os.environ, CDYN_CACHE_DIR=str(self.warm_cache / side))
        if cold:
            colds = []
            for k in range(self.repeats):
                env = dict(os.environ, CDYN_CACHE_DIR=str(self.work / f"cold-{N}-{k}"))
                wall, _, stdout, _ = measured(cmd, env, self.timeout)
                colds.append((wall, json.loads(stdout)["solver"]))
                if wall > SHORT_S:
                    break
            wall, solver = min(colds, key=lambda c: c[0])
            # where the cold time goes: the library build, the in-process total (the
            # rest of the wall time is the interpreter's start-up and imports)
            fig.update(cold_s=wall, cold_build_s=solver.get("backend_build_s"),
                       cold_setup_s=solver.get("setup_s"), cold_total_s=solver.get("total_s"))
        if best_of:  # a run that is timed: fill the warm cache first (this N's own work too)
            measured(cmd, warm_env, self.timeout)
        runs = self.repeat(cmd, warm_env, best_of)
        wall, rss, cpu, solver = (min(r[0] for r in runs), max(r[1] for r in runs),
                                  min(r[3] for r in runs),
                             best_timings([json.loads(r[2])["solver"] for r in runs],
                                          ("integrate_s", "stepping_s", "setup_s", "total_s")))
        import h5py  # cdyn's venv has it (the bench runs there)
        with h5py.File(out) as f:
            q_end = np.asarray(f["q"][-1])
        fig.update(wall_s=wall, rss_mb=rss, cpu_s=cpu, integrate_s=solver["integrate_s"],
                   stepping_s=solver["stepping_s"], nfev=solver["nfev"],
                   steps=solver["n_steps"], setup_s=solver.get("setup_s"),
                   total_s=solver.get("total_s"),
                   us_per_rhs=1e6 * solver["stepping_s"] / max(solver["nfev"], 1),
                   constraint_solve=solver.get("constraint_solve"), q=q_end)
        fig["per_step_s"] = fig["integrate_s"] / max(fig["steps"], 1)
        return fig

    def peer(self, name: str, N: int, setting: float, best_of: bool = True,
             extra: tuple = ()) -> dict:
        cmd = [self.peer_python, str(PEERS), name, str(N), str(self.t_end), str(setting),
               *map(str, extra)]
        runs = self.repeat(cmd, None, best_of)
        wall, rss = min(r[0] for r in runs), max(r[1] for r in runs)
        fig = best_timings([json.loads(r[2]) for r in runs], ("integrate_s", "setup_s"))
        fig.update(wall_s=wall, rss_mb=rss, q=np.asarray(fig["q"]))
        fig["us_per_rhs"] = 1e6 * fig["integrate_s"] / max(fig["nfev"], 1)
        fig["per_step_s"] = fig["integrate_s"] / max(fig["steps"], 1)
        if name == "pinocchio":
            fig["rtol"] = setting
        else:
            fig["dt"] = setting
        return fig

    def repeat(self, cmd: list[str], env: dict | None, best_of: bool) -> list[tuple]:
        """[(wall s, peak RSS MB, stdout)] of ``repeats`` runs of cmd (one when not
        ``best_of`` or when a run is longer than SHORT_S)."""
        runs = []
        for _ in range(self.repeats if best_of else 1):
            runs.append(measured(cmd, env, self.timeout))
            if runs[-1][0] > SHORT_S:
                break
        return runs

    def attempt(self, label: str, fn, *args, **kwargs) -> dict:
        """fn(*args) or {"not_run": why} when the process fails or times out."""
        try:
            return fn(*args, **kwargs)
        except (TimeoutError, RuntimeError, OSError, ValueError) as exc:
            self.log(f"  {label}: not run: {exc}")
            return {"not_run": str(exc)}


def best_timings(results: list[dict], keys: tuple[str, ...]) -> dict:
    """The first result with each timing of ``keys`` replaced by its minimum over the
    results (the runs are the same computation: each figure's best of the repeats)."""
    out = dict(results[0])
    for key in keys:
        values = [r[key] for r in results if r.get(key) is not None]
        if values:
            out[key] = min(values)
    return out


def pinocchio_fits(N: int) -> tuple[bool, str]:
    """Whether Pinocchio's Data (four nv x nv x nv tensors of doubles) fits in the share
    of the memory available now, and the reason when not."""
    need = 4 * 8 * N**3 / 2**20
    with open("/proc/meminfo") as f:
        avail = next(int(line.split()[1]) for line in f if line.startswith("MemAvailable"))
    avail_mb = avail / 1024
    if need <= PINOCCHIO_MEMORY_SHARE * avail_mb:
        return True, ""
    return False, (f"Pinocchio's Data holds 4 nv³ tensors (d2tau_*), {need:.0f} MB, over "
                   f"{PINOCCHIO_MEMORY_SHARE:.0%} of the {avail_mb:.0f} MB available")


def error(fig: dict, q_ref) -> float | None:
    if q_ref is None or "q" not in fig:
        return None
    return float(np.max(np.abs(np.asarray(fig["q"]) - np.asarray(q_ref))))


def measure_n(run: Runner, N: int, peers: bool, reused: dict | None,
              before: str | None) -> dict:
    """Every figure of one N (see the module docstring)."""
    row: dict = {"N": N, "load_before": os.getloadavg()[0]}
    fits, why = pinocchio_fits(N)
    have_pin = peers and fits
    # -- the peers (or the ones measured before)
    if reused is not None:
        for key in ("pinocchio", "mujoco", "reverse", "pinocchio_ladder"):
            if reused.get(key):
                row[key] = reused[key]
    elif peers:
        row["pinocchio"] = (run.attempt(f"N={N} pinocchio", run.peer, "pinocchio", N, RTOL)
                            if fits else {"not_run": why})
        row["mujoco"] = run.attempt(f"N={N} mujoco", run.peer, "mujoco", N, MUJOCO_DT,
                                    extra=(run.mujoco_budget,))
    # -- the reference: Pinocchio where it runs, else a tight cdyn run
    ref: dict = {}
    q_ref = None
    old_ref = (reused or {}).get("reference") or {}
    tight = run.attempt(f"N={N} cdyn rtol 1e-12", run.cdyn, N, *REFERENCE, best_of=False)
    if old_ref.get("q") is not None and old_ref.get("kind", "").startswith("Pinocchio"):
        ref = {k: v for k, v in old_ref.items() if k not in ("cross_check",)}
        q_ref = np.asarray(old_ref["q"])
    elif have_pin:
        p_ref = run.attempt(f"N={N} pinocchio reference", run.peer, "pinocchio", N,
                            REFERENCE[0], best_of=False)
        if "q" in p_ref:
            q_ref = p_ref["q"]
            check = run.attempt(f"N={N} pinocchio check", run.peer, "pinocchio", N,
                                REFERENCE_CHECK[0], best_of=False)
            ref = {"kind": "Pinocchio rtol 1e-12", "q": q_ref.tolist(),
                   "self_check": error(check, q_ref),
                   "self_check_kind": "Pinocchio rtol 1e-13"}
    if q_ref is None and "q" in tight:
        q_ref = tight["q"]
        check = run.attempt(f"N={N} cdyn rtol 1e-13", run.cdyn, N, *REFERENCE_CHECK,
                            best_of=False)
        ref = {"kind": "cdyn rtol 1e-12, atol 1e-14", "self_check": error(check, q_ref),
               "self_check_kind": "cdyn rtol 1e-13, atol 1e-15"}
    elif "q" in tight:
        ref.update(cross_check=error(tight, q_ref),
                   cross_check_kind="cdyn rtol 1e-12, atol 1e-14 against it")
    row["reference"] = ref
    # -- cdyn at the spec's setting, cold and warm
    row["cdyn"] = run.attempt(f"N={N} cdyn", run.cdyn, N, RTOL, ATOL, cold=True)
    if before:
        row["before"] = run.attempt(f"N={N} before", run.cdyn, N, RTOL, ATOL, cold=True,
                                    exe=before)
    for key in ("cdyn", "before", "pinocchio", "mujoco"):
        fig = row.get(key)
        if fig and "q" in fig and not fig.get("partial"):
            fig["error"] = error(fig, q_ref)
    # -- equal error: cdyn's ladders to Pinocchio's error at rtol 1e-8
    pin = row.get("pinocchio") or {}
    target = pin.get("error")
    if target is None:
        why = "no Pinocchio error at this N " + f"({pin.get('not_run', 'peers not run')})"
        row["matched"] = {"target": None, "not_matched": why}
        return row
    for key, rungs, first in (("", report_.relative_rungs(), row["cdyn"]),
                              ("_absolute", report_.absolute_rungs(), None)):
        row["cdyn_ladder" + key], row["matched" + key] = ladder(run, N, rungs, first,
                                                                 target, q_ref, pin)
    if reused is None and row["cdyn"].get("error") is not None:
        row["reverse"] = reverse_ladder(run, N, pin, row["cdyn"]["error"], q_ref)
    return row


def ladder(run: Runner, N: int, rungs: list, first: dict | None, target: float, q_ref,
           pin: dict) -> tuple[list, dict]:
    """cdyn over ``rungs`` [(rtol, atol)] loose to tight until the error is <= target
    (``first``: the first rung's figures, measured before); the rungs run and the matched
    row with its verdicts against Pinocchio."""
    tried = [first] if first is not None else []
    while report_.loosest_matching(tried, target) is None and len(tried) < len(rungs):
        rtol, atol = rungs[len(tried)]
        fig = run.attempt(f"N={N} cdyn rtol {rtol:g} atol {atol:g}", run.cdyn, N, rtol,
                          atol, best_of=False)
        fig["error"] = error(fig, q_ref)
        tried.append(fig)
    kept = [{k: f.get(k) for k in ("rtol", "atol", "error", "wall_s", "integrate_s", "steps")}
            for f in tried]
    hit = report_.loosest_matching(tried, target)
    if hit is None:
        return kept, {"target": target, "not_matched": "none on the ladder (down to rtol "
                      f"{rungs[-1][0]:g}, atol {rungs[-1][1]:g})"}
    if hit is not first:  # the best of repeats at the rung chosen
        again = run.attempt(f"N={N} cdyn matched", run.cdyn, N, hit["rtol"], hit["atol"])
        if "wall_s" in again:
            hit = {**again, "error": hit["error"]}
    return kept, {
        "target": target, "rtol": hit["rtol"], "atol": hit["atol"], "error": hit["error"],
        "wall_s": hit["wall_s"], "integrate_s": hit["integrate_s"], "steps": hit["steps"],
        "peer_wall_s": pin["wall_s"], "peer_integrate_s": pin["integrate_s"],
        "whole": report_.verdict(hit["wall_s"], pin["wall_s"]),
        "integration": report_.verdict(hit["integrate_s"], pin["integrate_s"])}


def reverse_ladder(run: Runner, N: int, pin: dict, target: float, q_ref) -> dict:
    """Pinocchio's loosest rtol (from 1e-8 up) whose error stays within ``target``."""
    ladder = [pin]
    for decade in report_.REVERSE_DECADES[1:]:
        if ladder[-1].get("error") is None or ladder[-1]["error"] > target:
            break
        rtol = report_.rung(decade)[0]
        fig = run.attempt(f"N={N} pinocchio rtol {rtol:g}", run.peer, "pinocchio", N, rtol,
                          best_of=False)
        fig["error"] = error(fig, q_ref)
        ladder.append(fig)
    hit = report_.loosest_within(ladder, target)
    if hit is None:
        return {"target": target, "not_matched": "not even at rtol 1e-8"}
    return {"target": target, "rtol": hit["rtol"], "error": hit["error"],
            "wall_s": hit["wall_s"], "integrate_s": hit["integrate_s"]}


def plain(value):
    """The figures for JSON: arrays out (but the reference's positions, for --peers-json)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items() if k != "q" or isinstance(v, list)}
    if isinstance(value, list):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def summary(rows: dict, log) -> dict:
    """The growth exponents and the goals' verdicts over the rows measured."""
    cdyn = {int(N): r.get("cdyn") or {} for N, r in rows.items()}
    out = {}
    for key, name in (("per_step_s", "integration per step"), ("wall_s", "warm whole run")):
        g = report_.growth(cdyn, key)
        if g:
            out[key + "_exponent"] = {"p": g[0], "from_N": g[1], "to_N": g[2]}
            goal = (f" (goal <= {report_.GROWTH_GOAL}: "
                    f"{'met' if g[0] <= report_.GROWTH_GOAL else 'MISSED'})"
                    if key != "wall_s" else "")
            log(f"cdyn {name} ~ N^{g[0]:.2f} from N = {g[1]} to {g[2]}{goal}")
    colds = {N: f["cold_s"] for N, f in cdyn.items() if f.get("cold_s")}
    if colds:
        worst = max(colds, key=colds.get)
        out["cold_max"] = {"N": worst, "cold_s": colds[worst], "goal_s": 2.0}
        log(f"cold whole run: largest {colds[worst]:.2f} s at N = {worst} (goal < 2 s: "
            f"{'met' if colds[worst] < 2.0 else 'MISSED'})")
    out["verdicts"] = {}
    for N in sorted(int(n) for n in rows):
        row = rows.get(N, rows.get(str(N)))
        for key, name in (("matched", "relative"), ("matched_absolute", "absolute")):
            m = row.get(key) or {}
            if m.get("not_matched"):
                log(f"N = {N}, {name} ladder: not matched ({m['not_matched']})")
            if not m.get("whole"):
                continue
            out["verdicts"].setdefault(str(N), {})[name] = {
                "rtol": m["rtol"], "atol": m["atol"], "whole": m["whole"],
                "integration": m["integration"]}
            log(f"N = {N}, {name} ladder (rtol {m['rtol']:g}, atol {m['atol']:g}): at equal "
                f"error cdyn is {m['whole']['verdict']} on the whole run "
                f"(x{m['whole']['ratio']:.2f}), {m['integration']['verdict']} on the "
                f"integration (x{m['integration']['ratio']:.2f})"
                + (" [goal: ahead from N = 30]" if N >= report_.AHEAD_FROM_N else ""))
    return out


def run(sizes, t_end: float = 1.0, peers: bool = True, peers_json: str | None = None,
        json_path: str | None = None, repeats: int = 3, timeout: float = TIMEOUT_S,
        peer_python: str = PEER_PYTHON, mujoco_budget: float = MUJOCO_BUDGET_S,
        before: str | None = None, log=print) -> dict:
    store = json.loads(Path(json_path).read_text()) if json_path and \
        Path(json_path).exists() else {"rows": {}}
    reused_rows = json.loads(Path(peers_json).read_text())["rows"] if peers_json else {}
    if peers and not peers_json and not Path(peer_python).exists():
        log(f"no peer environment at {peer_python}: peer rows skipped")
        peers = False
    with tempfile.TemporaryDirectory(prefix="chain-scale-") as tmp:
        runner = Runner(Path(tmp), t_end, repeats, timeout, peer_python, mujoco_budget, log)
        for N in sizes:
            started = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
            reused = reused_rows.get(str(N)) if peers_json else None
            row = measure_n(runner, N, peers and not peers_json, reused, before)
            row.update(started=started, load_after=os.getloadavg()[0], t_end=t_end)
            store["rows"][str(N)] = plain(row)
            log(f"N = {N} done ({started}, load {row['load_before']:.2f} -> "
                f"{row['load_after']:.2f})")
            if json_path:  # after every N: a long run keeps what it measured
                Path(json_path).write_text(json.dumps(store, indent=1))
    store["summary"] = summary(store["rows"], log)
    if json_path:
        Path(json_path).write_text(json.dumps(store, indent=1))
    return store


def rows(bench) -> None:
    """bench.py's section: the sizes of ``bench.chain_scale_sizes`` (default: SIZES up to
    100 with --quick, else SIZES)."""
    print("Chain scale: cdyn beside Pinocchio + DOP853 and MuJoCo RK4, at equal error")
    sizes = getattr(bench, "chain_scale_sizes", None) or (
        [s for s in SIZES if s <= 100] if getattr(bench, "quick", False) else SIZES)
    store = run(sizes, repeats=1 if getattr(bench, "quick", False) else 3,
                log=lambda text: print("  " + text, flush=True))
    for N, row in store["rows"].items():
        fig = row.get("cdyn") or {}
        if "wall_s" in fig:
            bench.row(f"chain N={N} cdyn warm whole run", fig["wall_s"], "s", "",
                      None, f"integration {fig['integrate_s']:.3g} s, error "
                      f"{fig.get('error') or math.nan:.1e}")
        for key, name in (("matched", "relative"), ("matched_absolute", "absolute")):
            m = row.get(key) or {}
            if m.get("whole"):
                ahead = m["whole"]["ratio"] > 1 if int(N) >= report_.AHEAD_FROM_N else None
                bench.row(f"chain N={N} equal error ({name}): Pinocchio / cdyn",
                          m["whole"]["ratio"], "", "> 1 (N >= 30)", ahead,
                          f"cdyn rtol {m['rtol']:g}, atol {m['atol']:g}; integration "
                          f"ratio {m['integration']['ratio']:.2f}")
    g = store["summary"].get("per_step_s_exponent")
    if g:
        bench.row("chain cdyn integration per step ~ N^p", g["p"], "",
                  f"p <= {report_.GROWTH_GOAL}", g["p"] <= report_.GROWTH_GOAL,
                  f"from N = {g['from_N']} to {g['to_N']}")
    cold = store["summary"].get("cold_max")
    if cold:
        bench.row("chain cdyn cold whole run, largest", cold["cold_s"], "s", "< 2 s",
                  cold["cold_s"] < cold["goal_s"], f"at N = {cold['N']}")
    bench.figures["chain_scale"] = store


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--json", default=None, help="merge the rows into this file (per N)")
    ap.add_argument("--no-peers", action="store_true", help="cdyn rows only")
    ap.add_argument("--peers-json", default=None,
                    help="reuse the peer rows and Pinocchio reference of this file")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many short runs")
    ap.add_argument("--timeout", type=float, default=TIMEOUT_S, help="per process, s")
    ap.add_argument("--mujoco-budget", type=float, default=MUJOCO_BUDGET_S)
    ap.add_argument("--before", default=None, help="another cdyn executable to compare")
    ap.add_argument("--peer-python", default=PEER_PYTHON)
    ap.add_argument("--markdown", default=None,
                    help="print the tables of a --json file written before, and exit")
    args = ap.parse_args(argv)
    if args.markdown:
        print(report_.markdown(json.loads(Path(args.markdown).read_text())["rows"]))
        return 0
    run([int(s) for s in args.sizes.split(",")], args.t_end, not args.no_peers,
        args.peers_json, args.json, args.repeats, args.timeout, args.peer_python,
        args.mujoco_budget, args.before, log=lambda text: print(text, flush=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
