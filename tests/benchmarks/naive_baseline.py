"""THE COMPARISON BASELINE -- not part of cdyn and never imported by it.

This is the script a user would write by hand instead of using cdyn: derive
the equation of motion with sympy, ``lambdify`` M, Q, A and b, evaluate the
Udwadia-Kalaba equation with ``numpy.linalg.pinv`` at every right-hand-side call and
integrate with ``scipy.integrate.solve_ivp(method="DOP853")``. ``tests/benchmarks/bench.py``
times this script (as a whole process: imports, derivation, integration, output) against
``cdyn run`` on the same problem.

    q_ddot = a + M^-1 A^T (A M^-1 A^T)^+ (b - A a),   a = M^-1 Q,   A q_ddot = b.

Usage::

    python tests/benchmarks/naive_baseline.py ex01 [-o OUT.npz]
    python tests/benchmarks/naive_baseline.py chain N [--t-end T] [-o OUT.npz]

It prints one JSON line: setup and integration times, the number of RHS calls and the
norm of the final state. It deliberately does nothing clever (no CSE, no compiled code, no caching).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp


def derive(q, q_dot, t, M, Q, phi):
    """A, b of phi_ddot = A q_ddot - b = 0 (the textbook way: Jacobians of sympy matrices)."""
    qv, qdv = sp.Matrix(q), sp.Matrix(q_dot)
    A = phi.jacobian(qv)
    phi_dot = A * qdv + phi.diff(t)
    b = -(phi_dot.jacobian(qv) * qdv + phi_dot.diff(t))
    return M, Q, A, b


def make_rhs(q, q_dot, t, M, Q, A, b):
    n = len(q)
    args = (t, *q, *q_dot)
    fM, fQ, fA, fb = (sp.lambdify(args, e, modules="numpy") for e in (M, Q, A, b))
    calls = [0]

    def rhs(tt, y):
        calls[0] += 1
        vals = (tt, *y)
        Mn = np.array(fM(*vals), dtype=float)
        Qn = np.array(fQ(*vals), dtype=float).ravel()
        An = np.array(fA(*vals), dtype=float)
        bn = np.array(fb(*vals), dtype=float).ravel()
        Minv = np.linalg.inv(Mn)
        a = Minv @ Qn
        K = An @ Minv @ An.T
        qdd = a + Minv @ An.T @ np.linalg.pinv(K) @ (bn - An @ a)
        return np.concatenate([y[n:], qdd])

    return rhs, calls


def example1():
    """Example 1 of Udwadia & Bulatovic at the paper's settings (same data as
    specs/paper/ex01_nonautonomous_parabola.yaml)."""
    t = sp.Symbol("t", real=True)
    x1, x2, x1d, x2d = sp.symbols("x1 x2 x1_dot x2_dot", real=True)
    k1, k2, g, c2, c4 = 1.0, -1.0, 1.0, 0.5, 0.5
    M = sp.eye(2)
    Q = sp.Matrix([-k1 * x1, -k2 * x2])
    phi = sp.Matrix([x1 - x2**2 / 2 - g * sp.sin(t)])
    y0 = np.array([c2**2 / 2, c2, g + c2 * c4, c4])  # consistent initial data, by hand
    times = 0.05 * np.arange(40001)
    return (x1, x2), (x1d, x2d), t, M, Q, phi, y0, (0.0, 2000.0), times, 2.5e-13, 1e-14


def chain(N: int, t_end: float):
    """A planar chain of N unit point masses with N unit links, the first pinned at the
    origin, under gravity, released at rest along a line 30 degrees below the horizontal
    (same data as tests/benchmarks/chain.py writes)."""
    t = sp.Symbol("t", real=True)
    xs = sp.symbols(f"x1:{N + 1}", real=True)
    ys = sp.symbols(f"y1:{N + 1}", real=True)
    xds = sp.symbols(f"x1_dot:{N + 1}", real=True)
    yds = sp.symbols(f"y1_dot:{N + 1}", real=True)
    q, q_dot = [], []
    for i in range(N):
        q += [xs[i], ys[i]]
        q_dot += [xds[i], yds[i]]
    g, L = 9.81, 1.0
    M = sp.eye(2 * N)
    Q = sp.Matrix([0 if j % 2 == 0 else -g for j in range(2 * N)])
    rows = []
    for i in range(N):
        px, py = (xs[i - 1], ys[i - 1]) if i else (0, 0)
        rows.append((xs[i] - px) ** 2 + (ys[i] - py) ** 2 - L**2)
    phi = sp.Matrix(rows)
    c, s = np.cos(np.pi / 6), -np.sin(np.pi / 6)
    y0 = np.zeros(4 * N)
    for i in range(N):
        y0[2 * i], y0[2 * i + 1] = (i + 1) * L * c, (i + 1) * L * s
    times = np.linspace(0.0, t_end, 101)
    return q, q_dot, t, M, Q, phi, y0, (0.0, t_end), times, 1e-8, 1e-10


def main(argv=None):
    started = time.perf_counter()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", choices=["ex01", "chain"])
    ap.add_argument("N", nargs="?", type=int, default=10)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("-o", "--output", default=None)
    args = ap.parse_args(argv)
    q, q_dot, t, M, Q, phi, y0, span, times, rtol, atol = (
        example1() if args.problem == "ex01" else chain(args.N, args.t_end))
    rhs, calls = make_rhs(q, q_dot, t, *derive(q, q_dot, t, M, Q, phi))
    setup = time.perf_counter() - started
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, span, y0, method="DOP853", t_eval=times, rtol=rtol, atol=atol)
    integrate = time.perf_counter() - t0
    if args.output:
        np.savez(args.output, t=sol.t, y=sol.y.T)
    print(json.dumps({"status": int(sol.status), "setup_s": setup, "integrate_s": integrate,
                      "nfev": int(sol.nfev), "n_samples": len(sol.t),
                      "y_final_norm": float(np.linalg.norm(sol.y[:, -1])),
                      "total_s": time.perf_counter() - started}))


if __name__ == "__main__":
    main()
