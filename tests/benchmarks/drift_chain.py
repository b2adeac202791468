"""Constraint drift on the planar 3-link chain: cdyn's formulations against joint angles.

The chain (tests/benchmarks/chain.py, Cartesian coordinates, unit masses and lengths,
g = 9.81, three length constraints) is released from rest on the straight line 30 degrees
below the horizontal and integrated over t in [0, 700] at rtol 1e-8, atol 1e-10, sampled
at 7001 times. The motion is chaotic, so the error of every run is measured against a
tight joint-angle reference, and that reference is checked against a second, independent
one (another derivation, another tolerance):

- reference A: Lagrange's equations in the absolute link angles theta_k, derived here with
  sympy from T and V written out (DOP853, rtol 1e-13);
- reference B: the same equations in closed form, written by hand
  (M_ij = (N - max(i, j)) cos(theta_i - theta_j), DOP853, rtol 3e-14);
- the minimal-coordinate baseline: Kane's method (sympy.physics.mechanics) in the same
  angles, scipy's DOP853 at the run's rtol/atol (what a user of PyDy would run).

Each cdyn run (`auto` = the default, `standard`, `baumgarte` with alpha = beta = 1) reports
its largest Cartesian position error against reference A and its integration time; since
the error of a chaotic motion depends on where the tolerance puts it, the default and the
baseline are also compared at matched cost (right-hand side evaluations) over a range of
tolerances.

    python tests/benchmarks/drift_chain.py [--t-end 700] [--samples 7001] [--no-sweep]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from chain import chain_spec  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CDYN = ROOT / ".venv" / "bin" / "cdyn"
#: The chain: links, gravity, initial angle (30 degrees below the horizontal, at rest).
N_LINKS, GRAVITY, THETA0 = 3, 9.81, -math.pi / 6
#: Reference tolerances (two different ones: the references must agree to 1e-8).
REF_A_RTOL, REF_B_RTOL = 1e-13, 3e-14


def mass_and_forcing_closed_form(N: int, g: float):
    """(theta, omega) -> (M (N, N), F (N,)) of M theta_ddot = F, written by hand.

    With unit masses and links, mass k (1-based) is at sum_{j<=k} (cos theta_j,
    sin theta_j); T = 1/2 sum_k |v_k|^2 gives M_ij = c_ij cos(theta_i - theta_j) with
    c_ij = N - max(i, j) (0-based: the number of masses beyond both links), and Lagrange's
    equations F_i = -sum_j c_ij sin(theta_i - theta_j) omega_j^2 - g (N - i) cos theta_i.
    """
    idx = np.arange(N)
    c = (N - np.maximum.outer(idx, idx)).astype(float)

    def terms(theta, omega):
        d = np.subtract.outer(theta, theta)
        M = c * np.cos(d)
        F = -(c * np.sin(d)) @ (omega ** 2) - g * (N - idx) * np.cos(theta)
        return M, F

    return terms


def mass_and_forcing_lagrange(N: int, g: float):
    """The same (M, F) from Lagrange's equations derived with sympy from T and V."""
    import sympy as sp

    th = sp.symbols(f"th0:{N}")
    om = sp.symbols(f"om0:{N}")
    x = [sum(sp.cos(th[j]) for j in range(k + 1)) for k in range(N)]
    y = [sum(sp.sin(th[j]) for j in range(k + 1)) for k in range(N)]
    xd = [sum(sp.diff(xk, th[j]) * om[j] for j in range(N)) for xk in x]
    yd = [sum(sp.diff(yk, th[j]) * om[j] for j in range(N)) for yk in y]
    T = sum(a ** 2 + b ** 2 for a, b in zip(xd, yd, strict=True)) / 2
    V = g * sum(y)
    M = sp.Matrix(N, N, lambda i, j: sp.diff(T, om[i], om[j]))
    # d/dt dT/d om_i = M_i. theta_ddot + sum_j d(dT/d om_i)/d th_j om_j
    F = sp.Matrix([-sum(sp.diff(sp.diff(T, om[i]), th[j]) * om[j] for j in range(N))
                   + sp.diff(T, th[i]) - sp.diff(V, th[i]) for i in range(N)])
    fM = sp.lambdify([th, om], sp.simplify(M), "numpy")
    fF = sp.lambdify([th, om], F, "numpy")

    def terms(theta, omega):
        return np.array(fM(theta, omega), dtype=float), \
            np.array(fF(theta, omega), dtype=float).ravel()

    return terms


def mass_and_forcing_kane(N: int, g: float):
    """(M, F) from Kane's method (sympy.physics.mechanics), as PyDy derives them."""
    import sympy as sp
    from sympy.physics import mechanics as me

    th = me.dynamicsymbols(f"th0:{N}")
    om = me.dynamicsymbols(f"om0:{N}")
    frame = me.ReferenceFrame("I")
    origin = me.Point("O")
    origin.set_vel(frame, 0)
    point, bodies, loads = origin, [], []
    for k in range(N):
        nxt = point.locatenew(f"P{k}", sp.cos(th[k]) * frame.x + sp.sin(th[k]) * frame.y)
        nxt.set_vel(frame, nxt.pos_from(origin).dt(frame).subs(
            {sp.diff(th[j]): om[j] for j in range(N)}))
        bodies.append(me.Particle(f"m{k}", nxt, 1))
        loads.append((nxt, -g * frame.y))
        point = nxt
    kane = me.KanesMethod(frame, q_ind=th, u_ind=om,
                          kd_eqs=[sp.diff(th[j]) - om[j] for j in range(N)])
    Fr, Frs = kane.kanes_equations(bodies, loads)
    sub = {th[j]: sp.Symbol(f"a{j}") for j in range(N)}
    sub.update({om[j]: sp.Symbol(f"w{j}") for j in range(N)})
    a = [sub[th[j]] for j in range(N)]
    w = [sub[om[j]] for j in range(N)]
    fM = sp.lambdify([a, w], kane.mass_matrix.subs(sub), "numpy")
    fF = sp.lambdify([a, w], kane.forcing.subs(sub), "numpy")

    def terms(theta, omega):
        return np.array(fM(theta, omega), dtype=float), \
            np.array(fF(theta, omega), dtype=float).ravel()

    return terms


def integrate_angles(terms, N: int, t_end: float, times: np.ndarray, rtol: float,
                     atol: float) -> tuple[np.ndarray, int, float]:
    """(theta (len(times), N), RHS evaluations, wall s) with scipy's DOP853."""
    def rhs(t, s):
        theta, omega = s[:N], s[N:]
        M, F = terms(theta, omega)
        return np.concatenate([omega, np.linalg.solve(M, F)])  # a fresh array per call

    s0 = np.concatenate([np.full(N, THETA0), np.zeros(N)])
    tick = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), s0, method="DOP853", t_eval=times, rtol=rtol,
                    atol=atol)
    wall = time.perf_counter() - tick
    if sol.status != 0:
        raise RuntimeError(sol.message)
    return sol.y[:N].T, int(sol.nfev), wall


def cartesian(theta: np.ndarray) -> np.ndarray:
    """(S, N) angles -> (S, 2N) [x1, y1, x2, y2, ...] of the masses."""
    x = np.cumsum(np.cos(theta), axis=1)
    y = np.cumsum(np.sin(theta), axis=1)
    out = np.empty((theta.shape[0], 2 * theta.shape[1]))
    out[:, 0::2], out[:, 1::2] = x, y
    return out


def cdyn_run(spec: Path, out: Path, *extra: str) -> tuple[np.ndarray, dict]:
    """(q (S, 2N), summary) of `cdyn run SPEC EXTRA...` (the samples read from the file)."""
    import h5py

    proc = subprocess.run([str(CDYN), "run", str(spec), "-o", str(out), "--json", "-q",
                           *extra], capture_output=True, text=True, check=False)
    if proc.returncode != 0 and not proc.stdout:
        raise RuntimeError(proc.stderr)
    summary = json.loads(proc.stdout)
    with h5py.File(out, "r") as f:
        q = np.array(f["q"])
    return q, summary


def max_position_error(q: np.ndarray, ref_q: np.ndarray) -> float:
    return float(np.max(np.abs(q - ref_q)))


RUNS = (("cdyn default (auto)", ()),
        ("cdyn --formulation standard", ("--formulation", "standard")),
        ("cdyn --formulation baumgarte", ("--formulation", "baumgarte")),
        ("cdyn --formulation projection --backend python",
         ("--formulation", "projection", "--backend", "python")))


def measure(t_end: float = 700.0, samples: int = 7001, rtol: float = 1e-8,
            atol: float = 1e-10, sweep: tuple[float, ...] = (), python_projection: bool = True,
            log=print) -> dict:
    """The benchmark's figures: the references' agreement, one row per run (label, max
    Cartesian error, integration s, RHS evaluations, note) and the matched-cost sweep rows
    (rtol, default error, nfev, s, Kane error, nfev, s)."""
    times = np.linspace(0.0, t_end, samples)
    N = N_LINKS
    ref_a, _, wa = integrate_angles(mass_and_forcing_lagrange(N, GRAVITY), N, t_end, times,
                                    REF_A_RTOL, 1e-14)
    ref_b, _, wb = integrate_angles(mass_and_forcing_closed_form(N, GRAVITY), N, t_end,
                                    times, REF_B_RTOL, 1e-15)
    ref = cartesian(ref_a)
    agree = max_position_error(cartesian(ref_b), ref)
    log(f"reference A (sympy Lagrange, rtol {REF_A_RTOL:g}) vs B (closed form, rtol "
        f"{REF_B_RTOL:g}): max |dr| = {agree:.2e}  ({wa:.0f} s, {wb:.0f} s)")
    kane = mass_and_forcing_kane(N, GRAVITY)
    base_theta, base_nfev, base_s = integrate_angles(kane, N, t_end, times, rtol, atol)
    rows = [("minimal coordinates (Kane + scipy DOP853)",
             max_position_error(cartesian(base_theta), ref), base_s, base_nfev, "")]
    sweep_rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        os.environ.setdefault("CDYN_CACHE_DIR", str(work / "cache"))
        spec = work / "chain3.yaml"
        spec.write_text(chain_spec(N, t_end=t_end, rtol=rtol, atol=atol, samples=samples))
        cdyn_run(spec, work / "warm.h5", "--t-end", "1")  # build the library first
        for label, extra in RUNS if python_projection else RUNS[:-1]:
            q, s = cdyn_run(spec, work / "run.h5", *extra)
            solver = s["solver"]
            rows.append((label, max_position_error(q, ref), solver["integrate_s"],
                         solver["nfev"], f"{solver['formulation']}, max |phi| "
                         f"{s['metrics'].get('max_abs_holonomic', float('nan')):.1e}"))
        for tol in sweep:
            q, s = cdyn_run(spec, work / "sweep.h5", "--rtol", f"{tol:g}",
                            "--atol", f"{tol * 1e-2:g}")
            th, nf, wall = integrate_angles(kane, N, t_end, times, tol, tol * 1e-2)
            sweep_rows.append((tol, max_position_error(q, ref), s["solver"]["nfev"],
                               s["solver"]["integrate_s"],
                               max_position_error(cartesian(th), ref), nf, wall))
    return {"reference_agreement": agree, "rows": rows, "sweep": sweep_rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=700.0)
    ap.add_argument("--samples", type=int, default=7001)
    ap.add_argument("--no-sweep", action="store_true", help="skip the matched-cost sweep")
    args = ap.parse_args(argv)
    print(f"3-link chain, t in [0, {args.t_end:g}], {args.samples} samples, rtol 1e-8, "
          "atol 1e-10")
    out = measure(args.t_end, args.samples,
                  sweep=() if args.no_sweep else (1e-6, 1e-7, 1e-8, 1e-9, 1e-10))
    print(f"{'run':<50} {'max |dr|':>9} {'integ. s':>9} {'nfev':>8}  notes")
    for label, err, wall, nfev, note in out["rows"]:
        print(f"{label:<50} {err:9.2e} {wall:9.3f} {nfev:8d}  {note}")
    if out["sweep"]:
        print("\nmatched cost: error against RHS evaluations over tolerances (atol = rtol/100)")
        print(f"{'rtol':>8} {'default err':>12} {'nfev':>8} {'s':>7}   "
              f"{'Kane err':>10} {'nfev':>8} {'s':>7}")
        for tol, e1, n1, s1, e2, n2, s2 in out["sweep"]:
            print(f"{tol:8.0e} {e1:12.2e} {n1:8d} {s1:7.3f}   {e2:10.2e} {n2:8d} {s2:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
