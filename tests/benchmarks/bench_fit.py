"""What forward sensitivities and `cdyn fit` cost.

1. A run with 2 sensitivities against one without: the tutorial's damped pendulum
   (specs/tutorial/damped_pendulum.yaml, t in [0, 6], rtol 1e-10), median ``integrate_s``
   of ``repeats`` runs each, interleaved, on the Python backend (where sensitivities run)
   and, for reference, the plain run on the compiled backend.
2. A fit of c and k to synthetic data (61 samples of theta with noise 0.01, seed 1, made
   by solve_ivp here) by `cdyn.fit` (exact Jacobian from the sensitivities) against
   today's way: scipy's least_squares (trf, the same start, bounds and weights) over
   ``cdyn.run`` calls with ``overrides`` and a 2-point finite-difference Jacobian. Wall
   time, the number of runs and the two estimates.

    python tests/benchmarks/bench_fit.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench import ROOT, Bench  # noqa: E402

SPEC = ROOT / "specs" / "tutorial" / "damped_pendulum.yaml"
TRUTH = {"c": 0.3, "k": 1.5}
SIGMA = 0.01


def _data(folder: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    """The synthetic measurement (t, theta) as a CSV file, made by solve_ivp."""
    from scipy.integrate import solve_ivp

    def f(_, y):
        return [y[1], -9.81 * np.sin(y[0]) - TRUTH["c"] * y[1] - TRUTH["k"] * y[0]]

    t = np.linspace(0, 6, 61)
    theta = solve_ivp(f, (0, 6), [1.0, 0.0], t_eval=t, rtol=1e-12, atol=1e-12).y[0]
    theta = theta + SIGMA * np.random.default_rng(1).normal(size=t.size)
    path = folder / "pendulum_data.csv"
    path.write_text("t,theta\n" + "".join(f"{a!r},{b!r}\n" for a, b in
                                          zip(t.tolist(), theta.tolist(), strict=True)))
    return path, t, theta


def _finite_difference_fit(t: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, int]:
    """least_squares over cdyn.run calls, 2-point Jacobian: (estimates, runs)."""
    from scipy.optimize import least_squares

    import cdyn

    runs = [0]

    def residuals(x):
        runs[0] += 1
        r = cdyn.run(SPEC, overrides={"c": float(x[0]), "k": float(x[1])}, output=False,
                     t_end=float(t[-1]))
        # the run's 121 samples include the data's 61 times (every other sample)
        return (np.interp(t, r.t, r.q[:, 0]) - theta) / SIGMA

    found = least_squares(residuals, [0.5, 2.0], method="trf", jac="2-point",
                          bounds=([0.0, -np.inf], [10.0, np.inf]), x_scale=[0.5, 2.0])
    return found.x, runs[0]


def rows(bench: Bench) -> None:
    """The two comparisons of the module docstring."""
    import cdyn

    print("Forward sensitivities and cdyn fit (tutorial damped pendulum)")
    plain, sens, compiled = [], [], []
    for _ in range(bench.repeats):
        plain.append(cdyn.run(SPEC, output=False, backend="python").solver["integrate_s"])
        r = cdyn.run(SPEC, output=False, sensitivities=["c", "k"])
        sens.append(r.solver["integrate_s"])
        compiled.append(cdyn.run(SPEC, output=False, backend="compiled")
                        .solver["integrate_s"])
    p, s, c = (statistics.median(x) for x in (plain, sens, compiled))
    bench.row("sensitivities: plain run (python)", p, "s")
    bench.row("sensitivities: run with 2 (python)", s, "s", "", None,
              f"ratio {s / p:.2f} to the plain Python run")
    bench.row("sensitivities: plain run (compiled)", c, "s", "", None,
              f"the sensitivity run is {s / c:.1f}x it")
    with tempfile.TemporaryDirectory(prefix="cdyn-bench-fit-") as work:
        data, t, theta = _data(Path(work))
        started = time.perf_counter()
        found = cdyn.fit(SPEC, data, "c,k", sigma={"theta": SIGMA}, bounds={"c": (0, 10)})
        exact_s = time.perf_counter() - started
        started = time.perf_counter()
        fd, fd_runs = _finite_difference_fit(t, theta)
        fd_s = time.perf_counter() - started
    est = np.array([found.estimates["c"], found.estimates["k"]])
    se = np.array([found.standard_errors["c"], found.standard_errors["k"]])
    bench.row("fit c, k: cdyn fit (exact Jacobian)", exact_s, "s", "", None,
              f"{found.n_evaluations} runs; c = {est[0]:.5f} +- {se[0]:.2g}, "
              f"k = {est[1]:.5f} +- {se[1]:.2g}")
    bench.row("fit c, k: least_squares + cdyn.run, FD", fd_s, "s", "", None,
              f"{fd_runs} runs; c = {fd[0]:.5f}, k = {fd[1]:.5f}; "
              f"|difference| / SE = {np.max(np.abs(fd - est) / se):.2g}; "
              f"ratio {fd_s / exact_s:.2f}")
    bench.figures["fit"] = {"plain_python_s": p, "sensitivities_s": s,
                            "plain_compiled_s": c, "fit_s": exact_s,
                            "fit_runs": found.n_evaluations, "fd_fit_s": fd_s,
                            "fd_runs": fd_runs, "estimates": est.tolist(),
                            "fd_estimates": fd.tolist()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cdyn-bench-fit-") as work:
        rows(Bench(args.repeats, Path(work)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
