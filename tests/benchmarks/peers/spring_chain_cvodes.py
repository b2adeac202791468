"""The stiff spring chain (specs/families/spring_chain.yaml) by CVODES through CasADi, the
model written out here in CasADi symbols (nothing here reads the spec or imports cdyn).

    python spring_chain_cvodes.py N T_END RTOL ATOL LINEAR_SOLVER [REPEATS]

Run by tests/benchmarks/bench_stiff_family.py in the benchmark environment
(/work/benchvenv: casadi is a benchmark-only package). CVODES: BDF, Newton with CasADi's
exact (AD) Jacobian and the linear solver LINEAR_SOLVER: ``lapacklu`` (dense LU),
``csparse`` (sparse LU: it keeps the band) or ``qr`` (CasADi's sparse QR, its default).
CasADi has no banded solver of its own for CVODES; the sparse ones factor the band.

Prints JSON: ``setup_s`` (building the integrator), ``integrate_s`` (the fastest of
REPEATS calls of the built integrator from the initial state to T_END: in process, warm),
the solver's ``n_steps``, ``nfev``, ``njev``, and the state at T_END, ``q`` (2N) and
``q_dot`` (2N) in the spec's order x1, y1, x2, y2, ...
"""

from __future__ import annotations

import json
import math
import sys
import time

import casadi as ca

#: The spec's parameters (specs/families/spring_chain.yaml).
G, L, K, C = 9.81, 1.0, 1e8, 1e6


def model(N: int):
    """(state, ode, initial state): unit masses at p_k, pivot p_0 = 0; link k from
    p_{k-1} to p_k has the tension K (l - L) + c dl/dt along it, pulling p_k towards
    p_{k-1} and p_{k-1} towards p_k (mass N has no link beyond it)."""
    q = ca.SX.sym("q", 2 * N)
    v = ca.SX.sym("v", 2 * N)
    zero = ca.SX(0)
    acc = [zero] * (2 * N)
    for k in range(N):
        x0, y0 = (zero, zero) if k == 0 else (q[2 * k - 2], q[2 * k - 1])
        u0, w0 = (zero, zero) if k == 0 else (v[2 * k - 2], v[2 * k - 1])
        dx, dy = q[2 * k] - x0, q[2 * k + 1] - y0
        length = ca.sqrt(dx**2 + dy**2)
        rate = (dx * (v[2 * k] - u0) + dy * (v[2 * k + 1] - w0)) / length
        s = (K * (length - L) + C * rate) / length
        acc[2 * k] -= s * dx
        acc[2 * k + 1] -= s * dy
        if k > 0:
            acc[2 * k - 2] += s * dx
            acc[2 * k - 1] += s * dy
    for k in range(N):
        acc[2 * k + 1] -= G
    y = ca.vertcat(q, v)
    ode = ca.vertcat(v, ca.vertcat(*acc))
    y0 = []
    for k in range(1, N + 1):
        y0 += [k * L * math.cos(math.pi / 6), -k * L * math.sin(math.pi / 6)]
    return y, ode, y0 + [0.0] * (2 * N)


def main(argv: list[str]) -> int:
    N, t_end, rtol, atol, solver = int(argv[0]), float(argv[1]), float(argv[2]), \
        float(argv[3]), argv[4]
    repeats = int(argv[5]) if len(argv) > 5 else 1
    started = time.perf_counter()
    y, ode, y0 = model(N)
    F = ca.integrator("F", "cvodes", {"x": y, "ode": ode}, 0.0, t_end,
                      {"reltol": rtol, "abstol": atol, "max_num_steps": 10**7,
                       "linear_solver": solver})
    setup_s = time.perf_counter() - started
    best, out = math.inf, None
    for _ in range(repeats):
        started = time.perf_counter()
        out = F(x0=y0)
        best = min(best, time.perf_counter() - started)
    yf = [float(v) for v in ca.DM(out["xf"]).full().ravel()]
    stats = F.stats()
    print(json.dumps({"setup_s": setup_s, "integrate_s": best,
                      "n_steps": int(stats.get("nsteps", -1)),
                      "nfev": int(stats.get("nfevals", -1)),
                      "njev": int(stats.get("njevals", stats.get("nsetups", -1))),
                      "q": yf[:2 * N], "q_dot": yf[2 * N:]}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
