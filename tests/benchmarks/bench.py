"""cdyn benchmarks against the hand-written baseline. Run with `make bench`.

Every figure is the median of --repeats fresh processes, cdyn and the baseline measured in
the same session, interleaved. "cold" runs get a new, empty cache folder
(CDYN_CACHE_DIR); "warm" runs reuse the folder of a previous run of the same spec.

    python tests/benchmarks/bench.py [--repeats 3] [--quick] [--strict] [--json OUT]

Targets (the performance requirements cdyn is held to):
  ex01 whole process, warm cache   <= 1/10 of the baseline script's wall time
  ex01 whole process, cold cache   <= 1/3 of the baseline's
  chain N=200 setup, cold          <= 30 s   (parse, derive, generate, compile)
  chain RHS evaluation             <= 3 x (Cholesky of M + m x m Cholesky solve), numpy
  chain N=50 whole run             <= 1/10 of the baseline's (warm cache)
  cdyn --help                      < 0.3 s;   cdyn check on ex01  < 1.5 s
                                   (median of >= 5 runs; the load average is printed, and
                                   the floors: python start-up, importing sympy + numpy)
Also measured (no target): Radau on the stiff spring (specs/stiff/stiff_spring.yaml)
compiled against the Python path (scipy's Radau), and Example 1 at the paper's settings
with --formulation constraint-velocity, compiled against the Python path.
--strict exits 1 when a target is missed (without it the table is only printed).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# The dense-LA reference is timed on one thread (like cdyn's C code; a loaded 2-core machine
# made multithreaded OpenBLAS 100x slower); the processes timed keep the caller's setting.
CHILD_ENV = dict(os.environ)
# The timed processes cache bytecode, as every installed Python program does: a sandbox that
# sets PYTHONDONTWRITEBYTECODE makes each process compile cdyn's ~40 modules from source
# (+30-40 ms of every run, none of it cdyn's work). The baseline gets the same setting.
BYTECODE_NOTE = ("bytecode cached (PYTHONDONTWRITEBYTECODE removed for the timed processes)"
                 if CHILD_ENV.pop("PYTHONDONTWRITEBYTECODE", None) is not None else
                 "bytecode cached")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]

PY = sys.executable
CDYN = str(Path(sys.executable).with_name("cdyn"))
EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
STIFF = ROOT / "specs" / "stiff" / "stiff_spring.yaml"
#: The benchmark chain: one spec for every N (``--set N=...``); tests/benchmarks/chain.py
#: writes the same system out entry by entry.
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
#: Start-up figures are the median of at least this many processes.
CLI_REPEATS = 5
BASELINE = HERE / "naive_baseline.py"


#: The sections kept in their own modules, ``tests/benchmarks/bench_<name>.py``, each with a
#: ``rows(bench)`` and a docstring saying what it measures (work-precision timing, dependent
#: constraint sets, sweeps with and without the store, equilibria --verify, the energy
#: balance, stiff specs against CVODES, the drivers built once, continuation, events,
#: templated families, sensitivities and fits, ...). One name per line.
SECTIONS = (
    "wp",
    "rank",
    "sweep",
    "sweep_store",
    "verify",
    "balance",
    "stiffcv",
    "drivers",
    "continuation",
    "events",
    "family_setup",
    "fit",
    "chain_scale",
    "contact",
    "stiff_family",
    "warm_phases",
)


def timed(cmd: list[str], env: dict | None = None) -> tuple[float, str]:
    """Wall time of one process and its stdout (raises when it fails)."""
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env or CHILD_ENV)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall, proc.stdout


def env_with(cache: Path) -> dict:
    env = dict(CHILD_ENV)
    env["CDYN_CACHE_DIR"] = str(cache)
    return env


class Bench:
    def __init__(self, repeats: int, workdir: Path):
        self.repeats = repeats
        self.work = workdir
        self.rows: list[dict] = []
        self.figures: dict = {}

    def cache(self) -> Path:
        return Path(tempfile.mkdtemp(prefix="cache-", dir=self.work))

    def cdyn_run(self, spec: Path, cache: Path, *extra: str) -> tuple[float, dict]:
        out = self.work / f"{spec.stem}.h5"
        wall, stdout = timed([CDYN, "run", str(spec), "-o", str(out), "--json", *extra],
                             env_with(cache))
        return wall, json.loads(stdout)

    def row(self, name: str, value: float, unit: str, target: str = "", ok: bool | None = None,
            note: str = ""):
        self.rows.append({"name": name, "value": value, "unit": unit, "target": target,
                          "ok": ok, "note": note})
        mark = "" if ok is None else ("PASS" if ok else "MISS")
        print(f"  {name:<44} {value:>10.4g} {unit:<4} {target:<16} {mark:<4} {note}",
              flush=True)

    # --- Example 1 ----------------------------------------------------------------------
    def example1(self):
        print("Example 1, t in [0, 2000], rtol 2.5e-13, atol 1e-14 (whole process)")
        base, cold, warm, python = [], [], [], []
        warm_cache = self.cache()
        self.cdyn_run(EX01, warm_cache)  # fill the warm cache
        for _ in range(self.repeats):
            base.append(timed([PY, str(BASELINE), "ex01", "-o",
                               str(self.work / "base.npz")])[0])
            cold.append(self.cdyn_run(EX01, self.cache())[0])
            wall, summary = self.cdyn_run(EX01, warm_cache)
            warm.append(wall)
        solver = summary["solver"]
        b, c, w = map(statistics.median, (base, cold, warm))
        self.row("baseline script (sympy+pinv+solve_ivp)", b, "s")
        self.row("cdyn run, cold cache", c, "s", "<= 1/3 baseline", c <= b / 3,
                 f"ratio {c / b:.3f}")
        self.row("cdyn run, warm cache", w, "s", "<= 1/10 baseline", w <= b / 10,
                 f"ratio {w / b:.3f}; integrate {solver['integrate_s']:.3f} s, "
                 f"{solver['n_steps']} steps, backend {solver['backend']}")
        if not self.quick:
            for _ in range(1):
                python.append(self.cdyn_run(EX01, warm_cache, "--backend", "python")[0])
            self.row("cdyn run --backend python (1 run)", python[0], "s", "", None,
                     f"ratio {python[0] / b:.3f}")
        self.figures["ex01"] = {"baseline_s": b, "cold_s": c, "warm_s": w,
                                "python_backend_s": python[0] if python else None,
                                "steps": solver["n_steps"]}

    # --- the chain ---------------------------------------------------------------------
    def chain(self, sizes: list[int]):
        print("Planar chain of N masses (n = 2N, m = N), t in [0, 1], rtol 1e-8, atol 1e-10")
        for N in sizes:
            size = ("--set", f"N={N}")
            cold_runs, warm_runs = [], []
            reps = self.repeats if N <= 50 else 1
            warm_cache = None
            for _ in range(reps):
                cache = self.cache()
                cold_runs.append(self.cdyn_run(CHAIN, cache, *size))
                warm_cache = cache
                warm_runs.append(self.cdyn_run(CHAIN, warm_cache, *size))

            def med(runs, key):
                return statistics.median(key(w, s) for w, s in runs)

            setup_cold = med(cold_runs, lambda w, s: w - s["solver"]["integrate_s"])
            setup_warm = med(warm_runs, lambda w, s: w - s["solver"]["integrate_s"])
            per_rhs = med(warm_runs, lambda w, s: s["solver"]["integrate_s"] /
                          max(1, s["solver"]["nfev"]))
            per_step = med(warm_runs, lambda w, s: s["solver"]["integrate_s"] /
                           max(1, s["solver"]["n_steps"]))
            whole_warm = med(warm_runs, lambda w, s: w)
            whole_cold = med(cold_runs, lambda w, s: w)
            ref = dense_linear_algebra(2 * N, N)
            backend = warm_runs[-1][1]["solver"]["backend"]
            self.row(f"N={N}: setup cold (wall - integration)", setup_cold, "s",
                     "<= 30 s" if N == 200 else "", setup_cold <= 30 if N == 200 else None)
            self.row(f"N={N}: setup warm (wall - integration)", setup_warm, "s")
            self.row(f"N={N}: per step", per_step * 1e3, "ms", "", None,
                     f"{warm_runs[-1][1]['solver']['n_steps']} steps, backend {backend}")
            self.row(f"N={N}: per RHS evaluation", per_rhs * 1e6, "us", "<= 3x dense LA",
                     per_rhs <= 3 * ref, f"dense LA (numpy chol M + m x m solve) "
                     f"{ref * 1e6:.1f} us; ratio {per_rhs / ref:.2f}")
            fig = {"setup_cold_s": setup_cold, "setup_warm_s": setup_warm,
                   "per_step_s": per_step, "per_rhs_s": per_rhs, "dense_la_s": ref,
                   "whole_cold_s": whole_cold, "whole_warm_s": whole_warm}
            if N == 50 or (self.baseline_all and N <= 50):
                base = statistics.median(
                    timed([PY, str(BASELINE), "chain", str(N)])[0]
                    for _ in range(self.repeats if not self.quick else 1))
                self.row(f"N={N}: baseline script", base, "s")
                self.row(f"N={N}: cdyn run, warm cache", whole_warm, "s",
                         "<= 1/10 baseline" if N == 50 else "",
                         whole_warm <= base / 10 if N == 50 else None,
                         f"ratio {whole_warm / base:.3f}")
                self.row(f"N={N}: cdyn run, cold cache", whole_cold, "s", "", None,
                         f"ratio {whole_cold / base:.3f}")
                fig["baseline_s"] = base
            self.figures[f"chain{N}"] = fig

    # --- the command line -------------------------------------------------------------
    def cli(self):
        load = os.getloadavg()[0]
        print(f"Command line (load average {load:.1f} on {os.cpu_count()} cores)")
        reps = max(CLI_REPEATS, self.repeats)

        def med(cmd, env=None):
            return statistics.median(timed(cmd, env)[0] for _ in range(reps))

        python_t = med([PY, "-c", "pass"])
        imports_t = med([PY, "-c", "import sympy, numpy"])
        help_t = med([CDYN, "--help"])
        check_t = med([CDYN, "check", str(EX01)], env_with(self.cache()))
        self.row("python start-up (floor)", python_t, "s")
        self.row("python -c 'import sympy, numpy' (floor)", imports_t, "s")
        self.row("cdyn --help", help_t, "s", "< 0.3 s", help_t < 0.3)
        self.row("cdyn check ex01", check_t, "s", "< 1.5 s", check_t < 1.5,
                 f"{check_t - imports_t:.2f} s above the import floor")
        self.figures["cli"] = {"help_s": help_t, "check_s": check_t, "python_s": python_t,
                               "import_sympy_numpy_s": imports_t, "load_average": load}

    # --- Radau and constraint-velocity in C ---------------------------------------------
    def stiff(self):
        print("Stiff spring (specs/stiff/stiff_spring.yaml), method Radau, t in [0, 20]")
        cache = self.cache()
        self.cdyn_run(STIFF, cache, "--method", "Radau")  # fill the cache
        runs = {"compiled": [], "python": []}
        for _ in range(self.repeats):
            for backend in runs:
                runs[backend].append(self.cdyn_run(STIFF, cache, "--method", "Radau",
                                                   "--backend", backend))
        fig = {}
        for backend, rs in runs.items():
            wall = statistics.median(w for w, _ in rs)
            integ = statistics.median(s["solver"]["integrate_s"] for _, s in rs)
            solver = rs[-1][1]["solver"]
            self.row(f"Radau {backend}: whole run", wall, "s", "", None,
                     f"integrate {integ:.4f} s, {solver['n_steps']} steps, "
                     f"{solver['nfev']} f, {solver['njev']} J, {solver['nlu']} LU, "
                     f"jacobian {solver['jacobian']}")
            fig[backend] = {"wall_s": wall, "integrate_s": integ, "steps": solver["n_steps"]}
        fig["integrate_ratio"] = fig["compiled"]["integrate_s"] / fig["python"]["integrate_s"]
        self.row("Radau integration, compiled / python", fig["integrate_ratio"], "")
        self.figures["stiff_radau"] = fig

    def constraint_velocity(self):
        print("Example 1 at the paper's settings, --formulation constraint-velocity")
        cache = self.cache()
        self.cdyn_run(EX01, cache, "--formulation", "constraint-velocity")
        rs = [self.cdyn_run(EX01, cache, "--formulation", "constraint-velocity")
              for _ in range(self.repeats)]
        wall = statistics.median(w for w, _ in rs)
        solver, metrics = rs[-1][1]["solver"], rs[-1][1]["metrics"]
        self.row("constraint-velocity compiled: whole run", wall, "s", "", None,
                 f"integrate {statistics.median(s['solver']['integrate_s'] for _, s in rs):.3f}"
                 f" s, {solver['n_steps']} steps, max|phi| "
                 f"{metrics['max_abs_holonomic']:.2g}, backend {solver['backend']}")
        fig = {"compiled_wall_s": wall, "max_abs_holonomic": metrics["max_abs_holonomic"]}
        if not self.quick:
            w, summary = self.cdyn_run(EX01, cache, "--formulation", "constraint-velocity",
                                       "--backend", "python")
            self.row("constraint-velocity python: whole run (1 run)", w, "s", "", None,
                     f"max|phi| {summary['metrics']['max_abs_holonomic']:.2g}; ratio "
                     f"{wall / w:.3f}")
            fig["python_wall_s"] = w
        self.figures["constraint_velocity"] = fig


def drift_chain_rows(bench: Bench) -> None:
    """The 3-link chain over [0, 700] (drift_chain.py): the default run's largest position
    error within 3x the minimal-coordinate baseline's, at most 2x standard's integration."""
    from drift_chain import measure

    print("3-link chain, t in [0, 700], rtol 1e-8: drift control (drift_chain.py)")
    out = measure(python_projection=False, log=lambda text: None)
    by = {label: (err, wall) for label, err, wall, _, _ in out["rows"]}
    base = by["minimal coordinates (Kane + scipy DOP853)"]
    default, standard = by["cdyn default (auto)"], by["cdyn --formulation standard"]
    ratio = default[0] / base[0]
    bench.row("chain3 drift: error default / minimal coords", ratio, "", "<= 3", ratio <= 3,
              f"{default[0]:.2e} vs {base[0]:.2e}; standard {standard[0]:.2e}")
    cost = default[1] / standard[1]
    bench.row("chain3 drift: integrate default / standard", cost, "", "<= 2", cost <= 2,
              f"{default[1]:.3f} s vs {standard[1]:.3f} s")
    bench.figures["drift_chain"] = {"rows": out["rows"],
                                    "reference_agreement": out["reference_agreement"]}


def dense_linear_algebra(n: int, m: int, reps: int = 50) -> float:
    """Median time of the dense linear algebra Eq. (5) needs at one state, with numpy/LAPACK:
    Cholesky of an n x n SPD M and a Cholesky solve of an m x m SPD system."""
    from scipy.linalg import cho_factor, cho_solve

    rng = np.random.default_rng(0)
    X = rng.normal(size=(n, n))
    M = X @ X.T + n * np.eye(n)
    Y = rng.normal(size=(m, m))
    K = Y @ Y.T + m * np.eye(m)
    r = rng.normal(size=m)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        np.linalg.cholesky(M)
        cho_solve(cho_factor(K, lower=True), r)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="chain N = 10, 50 only; fewer runs")
    ap.add_argument("--sizes", default=None, help="chain sizes, e.g. 10,50,200")
    ap.add_argument("--skip", default="",
                    help="comma list of sections: cli,ex01,stiff,cv,chain,drift, and "
                         + ",".join(SECTIONS))
    ap.add_argument("--baseline-all", action="store_true",
                    help="also time the baseline for chain N < 50")
    ap.add_argument("--strict", action="store_true", help="exit 1 when a target is missed")
    ap.add_argument("--chain-scale-sizes", default=None,
                    help="chain_scale's N, e.g. 30,300 (default 3..3000, 3..100 with --quick)")
    ap.add_argument("--json", default=None, help="write the figures here")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")] if args.sizes else (
        [10, 50] if args.quick else [10, 50, 200])
    skip = set(filter(None, args.skip.split(",")))
    with tempfile.TemporaryDirectory(prefix="cdyn-bench-") as work:
        bench = Bench(args.repeats, Path(work))
        bench.quick = args.quick
        bench.baseline_all = args.baseline_all
        bench.chain_scale_sizes = ([int(s) for s in args.chain_scale_sizes.split(",")]
                                   if args.chain_scale_sizes else None)
        print(f"cdyn benchmarks: median of {args.repeats} processes each; "
              f"{os.cpu_count()} cores; python {sys.version.split()[0]}; {BYTECODE_NOTE}\n"
              f"  {'figure':<44} {'value':>10} {'unit':<4} {'target':<16} result")
        if "cli" not in skip:
            bench.cli()
        if "ex01" not in skip:
            bench.example1()
        if "stiff" not in skip:
            bench.stiff()
        if "cv" not in skip:
            bench.constraint_velocity()
        if "chain" not in skip:
            bench.chain(sizes)
        if "drift" not in skip:
            drift_chain_rows(bench)
        for section in SECTIONS:  # each in its own module bench_<section>.py: rows(bench)
            if section not in skip:
                importlib.import_module(f"bench_{section}").rows(bench)
    missed = [r["name"] for r in bench.rows if r["ok"] is False]
    print(f"\n{len([r for r in bench.rows if r['ok']])} targets met, {len(missed)} missed"
          + (": " + "; ".join(missed) if missed else ""))
    if args.json:
        Path(args.json).write_text(json.dumps({"figures": bench.figures, "rows": bench.rows},
                                              indent=2))
    return 1 if (missed and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
