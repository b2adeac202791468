"""Measure the stiff/extreme study: every case x method x formulation through the CLI.

Usage (from the repository root):

    .venv/bin/python specs/stiff/measure.py [--cases NAME ...] [--json OUT.json]

Each run is ``cdyn run SPEC --method M --formulation F --json -o TMP.h5`` (plus the case's
extra options), stopped with SIGTERM after the case's time limit (the engine then writes
the partial result, status "interrupted"). The error column compares the stored samples
with the independent references of ``tests/reference/solutions.py`` (closed forms, the
paper's reduced/explicit equations integrated with scipy, the IVP Test Set's reference);
for Examples 10B and 12 it is max |psi| recomputed from the stored states.
The script prints one markdown table per case (the tables of README.md).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from tests.reference import solutions as R  # noqa: E402  (the independent references)

CDYN = str(ROOT / ".venv" / "bin" / "cdyn")
HERE = Path(__file__).resolve().parent
METHODS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")
FORMULATIONS = ("standard", "constraint-velocity", "projection", "baumgarte")


def _q_err(ref):
    def err(d):
        return f"{np.abs(d['q'] - ref(d['t'])).max():.1e}"
    return err


def _err_ex02(g):
    return _q_err(lambda t: R.ref_ex02(t, g=g))


def _err_rank_loss(d):
    q_ref = R.ref_rank_loss(d["t"])[0]
    e = np.abs(d["q"] - q_ref).max(axis=1)
    before, after = d["t"] < 0.99, d["t"] > 1.01
    out = f"{e[before].max():.1e} / "
    return out + (f"{e[after].max():.1e}" if after.any() else "-")


def _err_ex01(d):
    return f"{np.abs(d['q'] - R.ref_ex01(d['t'])[0]).max():.1e}"


def _err_long(d):
    t = d["t"]
    q_ref, qd_ref = R.ref_ex01(t)
    e = np.abs(d["q"][:, 1] - q_ref[:, 1])
    k = R.loglog_slope(t, d["phi"]) if t[-1] > 100 else float("nan")
    kd = R.loglog_slope(t, d["phi_dot"]) if t[-1] > 100 else float("nan")
    return f"x2 {e.max():.1e}; phi~t^{k:.2f}, phi_dot~t^{kd:.2f}"


def _err_caraxis(scale):
    def err(d):
        if abs(d["t"][-1] - 3.0) > 1e-9:
            return "-"
        y = np.concatenate([d["q"][-1], d["q_dot"][-1]]) / scale
        e = np.abs(y - R.CARAXIS_T3)
        return f"q {e[:4].max():.1e}, v {e[4:].max():.1e}"
    return err


def _err_psi(fn):
    def err(d):
        return f"psi {np.abs(fn(d['q'], d['q_dot'])).max():.1e}"
    return err


@dataclass
class Case:
    title: str
    spec: str
    args: tuple = ()
    err: object = None
    err_label: str = "max error"
    methods: tuple = METHODS
    formulations: tuple = FORMULATIONS
    timeout: float = 120.0
    rows: list = field(default_factory=list)


CASES = {
    "stiff_spring": Case("1. Stiff spring (K = 1e6, c = 1e3)", "stiff_spring",
                         err=_q_err(R.ref_stiff_spring), methods=("auto",) + METHODS),
    "stiff_spring_undamped": Case("1b. Stiff spring without dashpot (--set c=0)",
                                  "stiff_spring", ("--set", "c=0"),
                                  err=_q_err(lambda t: R.ref_stiff_spring(t, c=0.0)),
                                  methods=("auto", "DOP853", "RK45", "Radau", "LSODA"),
                                  formulations=("standard",)),
    "strong_damping": Case("2. Strong damping (zeta = 5000)", "strong_damping",
                           err=_q_err(lambda t: R.ref_strong_damping(t)[0]),
                           methods=("auto",) + METHODS),
    "ex02_near_singular": Case("3. Example 2, g = 0.2499 (passes 0.014 from the singular "
                               "point)", "ex02_near_singular", err=_err_ex02(0.2499)),
    "ex02_g_quarter": Case("3b. Example 2, g = 1/4 (--set g=0.25)", "ex02_near_singular",
                           ("--set", "g=0.25"), err=_err_ex02(0.25),
                           formulations=("standard", "constraint-velocity")),
    "ex02_at_singular": Case("3c. Example 2 started at the singular point",
                             "ex02_at_singular", formulations=("standard",
                                                               "constraint-velocity")),
    "ex03_high_powers": Case("4. Example 3, p = 11, s = 6, r = 8", "ex03_high_powers",
                             err=_q_err(R.ref_ex03)),
    "rank_loss": Case("5. Rank loss at t = 1 (tangent cylinders)",
                      "rank_loss_tangent_cylinders", err=_err_rank_loss,
                      err_label="error t<0.99 / t>1.01"),
    "redundant_duplicate": Case("6a. Redundant: the same constraint twice (+ derivative)",
                                "redundant_duplicate", err=_err_ex01),
    "redundant_dependent_ex06b": Case("6b. Dependent on the manifold: Ex. 6B + Eq. (96)",
                                      "redundant_dependent_ex06b", err=_q_err(R.ref_ex06b)),
    "redundant_dependent_ex06c": Case("6c. Dependent on the manifold: Ex. 6C + Eq. (97)",
                                      "redundant_dependent_ex06c", err=_q_err(R.ref_ex06c),
                                      methods=("DOP853", "RK45", "Radau"),
                                      formulations=("standard", "constraint-velocity"),
                                      timeout=60.0),
    "redundant_dependent_ex06d": Case("6d. Dependent: Ex. 6D + x = a, y = b",
                                      "redundant_dependent_ex06d", err=_q_err(R.ref_ex06d)),
    "ex10b": Case("7a. Example 10B, psi quadratic in z_dot, t = 500",
                  "nonholonomic_quadratic_ex10b", err=_err_psi(R.psi_ex10b),
                  err_label="max psi (recomputed)"),
    "ex12": Case("7b. Example 12, psi quadratic in x1_dot, x3_dot, t = 200",
                 "nonholonomic_quadratic_ex12", err=_err_psi(R.psi_ex12),
                 err_label="max psi (recomputed)"),
    "long_horizon": Case("8. Example 1 to t = 2000, rtol 2.5e-13, atol 1e-14",
                         "long_horizon_ex01", err=_err_long,
                         err_label="error vs Eq. (24); growth of |phi|, |phi_dot|",
                         timeout=120.0),
    "car_axis": Case("9. Car axis (mass 5e-4, unit springs), s = mu = 1", "car_axis_scaled",
                     err=_err_caraxis(1.0), err_label="error at t = 3 vs IVP Test Set",
                     timeout=200.0),
    "car_axis_1e8": Case("9b. Car axis, s = 1e8, mu = 1e-8 (masses 5e-12), atol 1e-4",
                         "car_axis_scaled", ("--set", "s=1e8", "--set", "mu=1e-8",
                                             "--atol", "1e-4"),
                         err=_err_caraxis(1e8), err_label="error at t = 3 (relative to s)",
                         methods=("DOP853",), formulations=("standard", "baumgarte")),
    "car_axis_1e-8": Case("9c. Car axis, s = 1e-8, mu = 1e8, atol 1e-20 (and unscaled "
                          "atol 1e-12)", "car_axis_scaled",
                          ("--set", "s=1e-8", "--set", "mu=1e8", "--atol", "1e-20"),
                          err=_err_caraxis(1e-8), err_label="error at t = 3 (relative to s)",
                          methods=("DOP853",), formulations=("standard", "baumgarte")),
    "car_axis_1e-8_unscaled": Case("9d. Car axis, s = 1e-8, mu = 1e8, atol 1e-12 "
                                   "(NOT scaled)", "car_axis_scaled",
                                   ("--set", "s=1e-8", "--set", "mu=1e8"),
                                   err=_err_caraxis(1e-8),
                                   err_label="error at t = 3 (relative to s)",
                                   methods=("DOP853",), formulations=("standard",)),
}


def run_one(case: Case, method: str, formulation: str, tmp: Path) -> dict:
    out = tmp / f"{case.spec}_{method}_{formulation}.h5"
    cmd = [CDYN, "run", str(HERE / f"{case.spec}.yaml"), "--method", method,
           "--formulation", formulation, "--json", "-o", str(out), *case.args]
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    timed_out = False
    try:
        stdout, stderr = proc.communicate(timeout=case.timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        proc.send_signal(signal.SIGTERM)
        try:
            stdout, stderr = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
    wall = time.perf_counter() - started
    row = {"method": method, "formulation": formulation, "rc": proc.returncode,
           "wall_s": wall, "timed_out": timed_out}
    try:
        summary = json.loads(stdout)
    except json.JSONDecodeError:
        row.update(status="timeout" if timed_out else "error",
                   message=(stderr.strip().splitlines() or ["(no output)"])[-1][:160])
        return row
    solver, metrics = summary["solver"], summary["metrics"]
    row.update(status=summary["status"], message=summary["message"],
               t_reached=solver["t_reached"], steps=solver["n_steps"], nfev=solver["nfev"],
               method_used=solver["method"], backend=solver.get("backend", "python"),
               stiff_bound=solver.get("stiff_bound"),
               stiffness_indicator=solver.get("stiffness_indicator"),
               integrate_s=solver["integrate_s"], total_s=solver["total_s"],
               notes=summary["initial"]["notes"])
    res = [v for k, v in metrics.items() if k.startswith("max_abs_")]
    row["max_residual"] = max(res) if res else None
    row["energy_drift"] = metrics.get("max_rel_drift_energy")
    if case.err is not None and out.exists():
        with h5py.File(out, "r") as f:
            d = {"t": f["t"][()], "q": f["q"][()], "q_dot": f["q_dot"][()]}
            if "residuals/holonomic" in f:
                d["phi"] = f["residuals/holonomic"][:, 0]
                d["phi_dot"] = f["residuals/holonomic_rate"][:, 0]
        if len(d["t"]) > 1:
            row["error"] = case.err(d)
    out.unlink(missing_ok=True)
    return row


def _fmt(x, spec=".1e"):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def table(case: Case) -> str:
    lines = [f"#### {case.title}", "",
             f"| method | formulation | status | t reached | steps | max residual | "
             f"energy drift | {case.err_label} | integrate s / total s | engine says |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in case.rows:
        says = []
        if r.get("method_used") and r["method_used"] != r["method"]:
            says.append(f"auto -> {r['method_used']}")
        if r.get("stiff_bound"):
            says.append(f"stiff_bound ({r['stiffness_indicator']:.2f})")
        if r.get("status") not in ("ok", None):
            says.append(r.get("message", "")[:110])
        for n in r.get("notes", []):
            if "rank A" in n:
                says.append("note: " + n.split(":")[0])
            elif "controlled by atol alone" in n:
                says.append("note: " + n.split(":")[0] + ": error controlled by atol alone")
        time_s = (f"{r['integrate_s']:.2f} / {r['total_s']:.2f}" if "integrate_s" in r
                  else f"- / {r['wall_s']:.0f} (wall)")
        if r.get("backend") == "compiled":
            time_s += " (C)"
        lines.append(
            f"| {r['method']} | {r['formulation']} | {r.get('status')} | "
            f"{_fmt(r.get('t_reached'), '.6g')} | {_fmt(r.get('steps'), 'd')} | "
            f"{_fmt(r.get('max_residual'))} | {_fmt(r.get('energy_drift'))} | "
            f"{r.get('error', '-')} | {time_s} | {'; '.join(says).replace('|', '/')} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--json", type=Path, default=None, help="also write all rows as JSON")
    ap.add_argument("--methods", default=None,
                    help="comma-separated subset of each case's methods")
    ap.add_argument("--formulations", default=None,
                    help="comma-separated subset of each case's formulations")
    ap.add_argument("--timeout", type=float, default=None,
                    help="cap every case's time limit at this many seconds")
    args = ap.parse_args(argv)
    keep_m = set(args.methods.split(",")) if args.methods else None
    keep_f = set(args.formulations.split(",")) if args.formulations else None
    for case in CASES.values():
        if keep_m:
            case.methods = tuple(m for m in case.methods if m in keep_m)
        if keep_f:
            case.formulations = tuple(f for f in case.formulations if f in keep_f)
        if args.timeout:
            case.timeout = min(case.timeout, args.timeout)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.cases:
            case = CASES[name]
            for method in case.methods:
                for formulation in case.formulations:
                    if method == "LSODA" and formulation == "projection":
                        continue  # refused by the engine (exit 2)
                    row = run_one(case, method, formulation, Path(tmp))
                    case.rows.append(row)
                    print(f"[{name}] {method} {formulation}: {row.get('status')} "
                          f"{row.get('error', '')}", file=sys.stderr, flush=True)
            results[name] = case.rows
            print(table(case) + "\n", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=str))


if __name__ == "__main__":
    main()
