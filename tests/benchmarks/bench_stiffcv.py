"""Stiff small systems against CVODES, the Radau step counts at tight tolerances, and the
start-up ratios (bench.py's `stiffcv` section; needs casadi, a benchmark-only package).

Rows:

- per stiff spec (specs/stiff/stiff_spring.yaml, strong_damping.yaml, car_axis_scaled.yaml):
  the whole process of a warm `cdyn run` (Radau) and of cvodes_stiff.py (CVODES through
  CasADi, the model written by hand) at matched error: cdyn runs at the spec's tolerances,
  its error against an independent reference (tests/reference/solutions.py) is measured,
  and CVODES runs at the loosest tolerance of a ladder (the spec's atol/rtol ratio kept)
  whose error is no larger. Target: cdyn <= 1.5 x CVODES.
- Radau steps at rtol 1e-10 / steps at rtol 1e-9 (the spec's atol/rtol ratio), with the
  error at both and CVODES's steps and error there (does CVODES itself reach them?).
  Target: <= 3.
- cold `cdyn run` of Example 1 (fresh cache) / `python -c "import numpy, sympy, h5py"`
  (target <= 2) and warm / `python -c "import numpy, h5py, typer"` (target <= 1.5).

Every ratio is of medians of interleaved processes measured in this run.
"""

from __future__ import annotations

import importlib.util
import json
import os
import statistics
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))
from tests.reference.solutions import (  # noqa: E402
    CARAXIS_T3,
    ref_stiff_spring,
    ref_strong_damping,
)

STIFF_DIR = ROOT / "specs" / "stiff"
CVODES_SCRIPT = HERE / "cvodes_stiff.py"
EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
#: spec -> (rtol, atol) of its `simulate` section, and cdyn's method for it.
SPECS = {"stiff_spring": (1e-6, 1e-9, "Radau"), "strong_damping": (1e-6, 1e-9, "Radau"),
         "car_axis_scaled": (1e-10, 1e-12, "Radau")}
#: CVODES tolerance ladder: the spec's rtol times 10**(-j/2) (atol keeps its ratio).
LADDER = [x / 2 for x in range(-6, 13)]
#: Below this CVODES stops with "too much accuracy requested".
TIGHTEST_RTOL = 1e-14


def error(name: str, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray) -> float:
    """Largest error against the spec's reference: stiff spring positions (the reference
    is positions only), strong damping positions and velocities at every sample (its
    positions alone are ~1e-14 accurate at rtol 1e-6), car axis positions and velocities
    at t = 3 (the IVP Test Set's reference)."""
    if name == "stiff_spring":
        return float(np.abs(q - ref_stiff_spring(t)).max())
    if name == "strong_damping":
        q_ref, q_dot_ref = ref_strong_damping(t)
        return float(max(np.abs(q - q_ref).max(), np.abs(q_dot - q_dot_ref).max()))
    return float(np.abs(np.r_[q[-1], q_dot[-1]] - CARAXIS_T3).max())


def cdyn_error(bench, name: str, cache: Path, *extra: str) -> tuple[float, dict]:
    from cdyn import open_result

    wall, summary = bench.cdyn_run(STIFF_DIR / f"{name}.yaml", cache, *extra)
    r = open_result(summary["output"])
    return error(name, np.asarray(r.t), np.asarray(r.q), np.asarray(r.q_dot)), summary


def cvodes(name: str, rtol: float, atol: float, out: Path) -> list[str]:
    return [sys.executable, str(CVODES_SCRIPT), name, repr(rtol), repr(atol), str(out)]


def matched_tolerance(bench, name: str, target: float) -> tuple[float, float, float]:
    """(rtol, atol, error) of the loosest ladder tolerance whose CVODES error <= target
    (the tightest one when none is)."""
    from bench import timed

    rtol0, atol0, _ = SPECS[name]
    best = None
    for j in LADDER:
        rtol, atol = rtol0 * 10**-j, atol0 * 10**-j
        if rtol < TIGHTEST_RTOL:
            break
        out = bench.work / f"cv-{name}.npz"
        timed(cvodes(name, rtol, atol, out))
        d = np.load(out)
        err = error(name, d["t"], d["q"], d["q_dot"])
        best = (rtol, atol, err)
        if err <= target:
            break
    return best


def whole_process(bench, name: str):
    from bench import timed

    rtol, atol, method = SPECS[name]
    cache = bench.cache()
    spec = STIFF_DIR / f"{name}.yaml"
    bench.cdyn_run(spec, cache, "--method", method)  # fill the cache
    err, summary = cdyn_error(bench, name, cache, "--method", method)
    cv_rtol, cv_atol, cv_err = matched_tolerance(bench, name, err)
    out = bench.work / f"cv-{name}.npz"
    walls, cv_walls, floors = [], [], []
    for _ in range(bench.repeats):
        walls.append(bench.cdyn_run(spec, cache, "--method", method)[0])
        cv_walls.append(timed(cvodes(name, cv_rtol, cv_atol, out))[0])
        # cdyn's own import floor: no cdyn process can be faster than these imports
        floors.append(timed([sys.executable, "-c", "import numpy, h5py, typer"])[0])
    w, c = statistics.median(walls), statistics.median(cv_walls)
    floor = statistics.median(floors)
    low = min(walls) / min(cv_walls)  # the fastest runs' ratio (see start_up)
    d = np.load(out)
    s = summary["solver"]
    bench.row(f"{name}: CVODES whole process", c, "s", "", None,
              f"rtol {cv_rtol:.3g}, error {cv_err:.2g}, {int(d['n_steps'])} steps")
    bench.row(f"{name}: cdyn {method} warm whole process", w, "s", "<= 1.5 x CVODES",
              w <= 1.5 * c, f"ratio {w / c:.2f}; error {err:.2g}, {s['n_steps']} steps, "
              f"{s['njev']} J, integrate {s['integrate_s']:.3f} s, "
              f"replays {summary['solver'].get('audit_replays', '?')}; import floor "
              f"{floor:.3f} s = {floor / c:.2f} x CVODES; fastest runs {low:.2f}")
    bench.figures[f"stiffcv_{name}"] = {"cdyn_s": w, "cvodes_s": c, "cdyn_error": err,
                                        "cvodes_error": cv_err, "cvodes_rtol": cv_rtol,
                                        "import_floor_s": floor, "fastest_ratio": low}


def tight_steps(bench, name: str):
    from bench import timed

    rtol0, atol0, _ = SPECS[name]
    ratio = atol0 / rtol0
    cache = bench.cache()
    got = {}
    for rtol in (1e-9, 1e-10):
        args = ("--method", "Radau", "--rtol", repr(rtol), "--atol", repr(rtol * ratio))
        bench.cdyn_run(STIFF_DIR / f"{name}.yaml", cache, *args)
        err, summary = cdyn_error(bench, name, cache, *args)
        out = bench.work / f"cv-{name}-tight.npz"
        timed(cvodes(name, rtol, rtol * ratio, out))
        d = np.load(out)
        got[rtol] = (summary["solver"], err, int(d["n_steps"]),
                     error(name, d["t"], d["q"], d["q_dot"]))
    (a, ea, ca, eca), (b, eb, cb, ecb) = got[1e-9], got[1e-10]
    r = b["n_steps"] / a["n_steps"]
    bench.row(f"{name}: Radau steps rtol 1e-10 / 1e-9", r, "", "<= 3", r <= 3,
              f"{a['n_steps']} -> {b['n_steps']} steps, {a['njev']} -> {b['njev']} J, "
              f"error {ea:.2g} -> {eb:.2g}; CVODES {ca} -> {cb} steps, error {eca:.2g} -> "
              f"{ecb:.2g} (atol/rtol {ratio:g})")
    bench.figures[f"stiffcv_{name}_tight"] = {"steps": [a["n_steps"], b["n_steps"]],
                                              "error": [ea, eb], "cvodes_steps": [ca, cb],
                                              "cvodes_error": [eca, ecb]}


def start_up(bench):
    from bench import PY, env_with, timed

    out = bench.work / "ex01.h5"
    cmd = [str(Path(sys.executable).with_name("cdyn")), "run", str(EX01), "-o", str(out)]
    warm_cache = bench.cache()
    timed(cmd, env_with(warm_cache))
    cold, warm, floor_cold, floor_warm = [], [], [], []
    for _ in range(max(bench.repeats, 3)):
        floor_cold.append(timed([PY, "-c", "import numpy, sympy, h5py"])[0])
        cold.append(timed(cmd, env_with(bench.cache()))[0])
        floor_warm.append(timed([PY, "-c", "import numpy, h5py, typer"])[0])
        warm.append(timed(cmd, env_with(warm_cache))[0])
    fc, c, fw, w = map(statistics.median, (floor_cold, cold, floor_warm, warm))
    # The ratio of the fastest runs too: this machine's noise (a virtual machine; the floor
    # ranged over 0.17-0.33 s at load 1 with nothing else running) only adds time, and the
    # floor's medians moved more than cdyn's, so a ratio of medians swung over 1.5-1.9.
    low = {"cold": min(cold) / min(floor_cold), "warm": min(warm) / min(floor_warm)}
    bench.row("import numpy, sympy, h5py (floor)", fc, "s")
    bench.row("ex01 cold cdyn run / floor", c / fc, "", "<= 2", c / fc <= 2,
              f"{c:.2f} s; fastest runs {low['cold']:.2f}")
    bench.row("import numpy, h5py, typer (floor)", fw, "s")
    bench.row("ex01 warm cdyn run / floor", w / fw, "", "<= 1.5", w / fw <= 1.5,
              f"{w:.2f} s; fastest runs {low['warm']:.2f}")
    bench.figures["stiffcv_startup"] = {"cold_s": c, "warm_s": w, "floor_cold_s": fc,
                                        "floor_warm_s": fw, "fastest_ratio": low}


def rows(bench) -> None:
    """bench.py's `stiffcv` section (skipped with a note when casadi is not installed)."""
    if importlib.util.find_spec("casadi") is None:
        print("Stiff specs vs CVODES: skipped (pip install casadi: a benchmark-only package)")
    else:
        print(f"Stiff specs vs CVODES (CasADi), whole process (load {os.getloadavg()[0]:.1f})")
        for name in SPECS:
            whole_process(bench, name)
        print("Radau at tight tolerances (spec's atol/rtol ratio)")
        for name in ("stiff_spring", "car_axis_scaled"):
            tight_steps(bench, name)
    print(f"Start-up against the import floors (load {os.getloadavg()[0]:.1f})")
    start_up(bench)


if __name__ == "__main__":  # this section alone: python tests/benchmarks/bench_stiffcv.py
    sys.path.insert(0, str(HERE))
    import tempfile

    from bench import Bench

    with tempfile.TemporaryDirectory(prefix="cdyn-bench-") as work:
        b = Bench(int(os.environ.get("REPEATS", "3")), Path(work))
        rows(b)
        print(json.dumps(b.figures, indent=1))
