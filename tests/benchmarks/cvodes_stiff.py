"""The baseline of bench_stiffcv.py: CVODES (SUNDIALS, through CasADi) on the three stiff specs,
each model written out by hand from its YAML (nothing here reads a spec or calls cdyn).

    python tests/benchmarks/cvodes_stiff.py SPEC RTOL ATOL OUT.npz

SPEC is stiff_spring, strong_damping or car_axis_scaled. The script is timed as a whole
process (import casadi, build the model, integrate, write the samples): what a person who
wrote the model by hand in CasADi would run. OUT.npz holds t (N,), q (N, n), q_dot (N, n)
at the spec's sample times and the solver's statistics (n_steps, nfev, njev).

The models:

- stiff_spring: Example 1's parabola x1 = x2**2/2 + g sin t eliminated by hand (minimal
  coordinates x2, x3; unit masses): with A = [1, -x2, 0] and b = x2_dot**2 - g sin t,
  lambda = (b - A Q) / (A A^T), x2_ddot = Q2 - x2 lambda, x3_ddot = Q3; x1, x1_dot follow
  from the constraint.
- strong_damping: Eq. (5) with A = [1, -1], b = 0 (the line x1 = x2): lambda = -(Q1 - Q2)/2
  (a linear constraint stays satisfied exactly by a linear multistep method).
- car_axis_scaled: Eq. (5) with M = k I, the two holonomic constraints, A = dphi/dq and
  b = -(d/dt)(A q_dot + phi_t) at fixed q_ddot, differentiated by CasADi's AD.
"""

from __future__ import annotations

import math
import sys

import casadi as ca
import numpy as np

#: t_end and the number of samples of each spec (specs/stiff/*.yaml, `simulate`, `output`).
GRID = {"stiff_spring": (20.0, 201), "strong_damping": (10.0, 101),
        "car_axis_scaled": (3.0, 301)}


def stiff_spring():
    k1, k2, g, K, c = 1.0, -1.0, 1.0, 1e6, 1e3
    t = ca.SX.sym("t")
    x2, x3, v2, v3 = (ca.SX.sym(n) for n in ("x2", "x3", "v2", "v3"))
    x1 = x2**2 / 2 + g * ca.sin(t)
    Q1 = -k1 * x1
    Q2 = -k2 * x2 - K * (x2 - x3) - c * (v2 - v3)
    Q3 = -K * (x3 - x2) - c * (v3 - v2)
    b = v2**2 - g * ca.sin(t)
    lam = (b - (Q1 - x2 * Q2)) / (1 + x2**2)
    y = ca.vertcat(x2, x3, v2, v3)
    ode = ca.vertcat(v2, v3, Q2 - x2 * lam, Q3)
    y0 = [0.5, 0.5, 0.5, 0.5]

    def full(tt, Y):
        x2, x3, v2, v3 = Y.T
        x1 = x2**2 / 2 + g * np.sin(tt)
        q = np.column_stack([x1, x2, x3])
        qd = np.column_stack([x2 * v2 + g * np.cos(tt), v2, v3])
        return q, qd

    return t, y, ode, y0, full


def strong_damping():
    k, c, u0 = 1.0, 1e4, 1.0
    t = ca.SX.sym("t")
    x1, x2, v1, v2 = (ca.SX.sym(n) for n in ("x1", "x2", "v1", "v2"))
    Q1, Q2 = -2 * k * x1, -2 * c * v2
    lam = -(Q1 - Q2) / 2
    y = ca.vertcat(x1, x2, v1, v2)
    ode = ca.vertcat(v1, v2, Q1 + lam, Q2 - lam)
    r = u0 / math.sqrt(2)
    return t, y, ode, [r, r, 0.0, 0.0], lambda tt, Y: (Y[:, :2], Y[:, 2:])


def car_axis_scaled():
    eps, Mb, g, w, L, L0, r = 1e-2, 10.0, 1.0, 10.0, 1.0, 0.5, 0.1
    k = Mb * eps**2 / 2
    t = ca.SX.sym("t")
    q = ca.SX.sym("q", 4)
    qd = ca.SX.sym("qd", 4)
    xl, yl, xr, yr = (q[i] for i in range(4))
    yb = r * ca.sin(w * t)
    xb = ca.sqrt(L**2 - yb**2)
    Ll = ca.sqrt(xl**2 + yl**2)
    Lr = ca.sqrt((xr - xb) ** 2 + (yr - yb) ** 2)
    Q = ca.vertcat((L0 - Ll) * xl / Ll, (L0 - Ll) * yl / Ll - k * g,
                   (L0 - Lr) * (xr - xb) / Lr, (L0 - Lr) * (yr - yb) / Lr - k * g)
    phi = ca.vertcat(xb * xl + yb * yl, (xl - xr) ** 2 + (yl - yr) ** 2 - L**2)
    A = ca.jacobian(phi, q)
    phi_dot = A @ qd + ca.jacobian(phi, t)
    b = -(ca.jacobian(phi_dot, q) @ qd + ca.jacobian(phi_dot, t))
    a = Q / k
    lam = ca.solve(A @ A.T / k, b - A @ a)
    y = ca.vertcat(q, qd)
    ode = ca.vertcat(qd, a + A.T @ lam / k)
    y0 = [0.0, L0, L, L0, -L0 / L, 0.0, -L0 / L, 0.0]
    return t, y, ode, y0, lambda tt, Y: (Y[:, :4], Y[:, 4:])


MODELS = {"stiff_spring": stiff_spring, "strong_damping": strong_damping,
          "car_axis_scaled": car_axis_scaled}


def solve(name: str, rtol: float, atol: float):
    """(t (N,), q (N, n), q_dot (N, n), stats) of CVODES (BDF, Newton, dense direct
    linear solver with CasADi's exact Jacobian) at the spec's sample times."""
    t, y, ode, y0, full = MODELS[name]()
    t_end, samples = GRID[name]
    grid = np.linspace(0.0, t_end, samples)
    F = ca.integrator("F", "cvodes", {"x": y, "t": t, "ode": ode}, 0.0, grid[1:],
                      {"reltol": rtol, "abstol": atol, "max_num_steps": 10**7})
    Y = np.column_stack([y0, np.asarray(F(x0=y0)["xf"])]).T
    q, q_dot = full(grid, Y)
    stats = F.stats()
    return grid, q, q_dot, {"n_steps": int(stats.get("nsteps", -1)),
                            "nfev": int(stats.get("nfevals", -1)),
                            "njev": int(stats.get("njevals", stats.get("nsetups", -1)))}


def main(argv: list[str]) -> int:
    name, rtol, atol, out = argv[0], float(argv[1]), float(argv[2]), argv[3]
    t, q, q_dot, stats = solve(name, rtol, atol)
    np.savez(out, t=t, q=q, q_dot=q_dot, **stats)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
