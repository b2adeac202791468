"""What forward sensitivities and `cdyn fit` cost.

1. A run with 2 sensitivities against one without: the tutorial's damped pendulum
   (specs/tutorial/damped_pendulum.yaml, t in [0, 6], rtol 1e-10), median ``integrate_s``
   of ``repeats`` runs each, interleaved, on both backends (the C drivers integrate the
   sensitivities beside the state, csrc/uk_sens.c).
2. A fit of c and k to synthetic data (61 samples of theta with noise 0.01, seed 1, made
   by solve_ivp here) by `cdyn.fit` (exact Jacobian from the sensitivities, integrated on
   the compiled backend) against scipy's least_squares (trf, the same start, bounds and
   weights) over compiled ``cdyn.run`` calls with ``overrides`` and a 2-point
   finite-difference Jacobian. Wall time, the number of runs and the two estimates.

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
                     t_end=float(t[-1]), backend="compiled")
        # the run's 121 samples include the data's 61 times (every other sample)
        return (np.interp(t, r.t, r.q[:, 0]) - theta) / SIGMA

    found = least_squares(residuals, [0.5, 2.0], method="trf", jac="2-point",
                          bounds=([0.0, -np.inf], [10.0, np.inf]), x_scale=[0.5, 2.0])
    return found.x, runs[0]


def rows(bench: Bench) -> None:
    """The two comparisons of the module docstring."""
    import cdyn

    print("Forward sensitivities and cdyn fit (tutorial damped pendulum)")
    # integrate_s (the run's integration with its fixed cost around the stepping: driver
    # set-up, samples, audits) and stepping_s (the method's own work, timed in C on the
    # compiled backend): a compiled run's integrate_s is ~1 ms, where a GC pause or the
    # load of the machine is an outlier the median of a few repeats may not remove
    times = {(backend, k, f): [] for backend in ("python", "compiled") for k in (0, 2)
             for f in ("integrate_s", "stepping_s")}
    for _ in range(bench.repeats):
        for backend in ("python", "compiled"):
            for k in (0, 2):
                solver = cdyn.run(SPEC, output=False, backend=backend,
                                  sensitivities=["c", "k"] if k else None).solver
                for f in ("integrate_s", "stepping_s"):
                    times[(backend, k, f)].append(solver[f])
    med = {key: statistics.median(v) for key, v in times.items()}
    for backend in ("python", "compiled"):
        plain, sens = med[(backend, 0, "integrate_s")], med[(backend, 2, "integrate_s")]
        plain_step, sens_step = med[(backend, 0, "stepping_s")], med[(backend, 2, "stepping_s")]
        bench.row(f"sensitivities: plain run ({backend})", plain, "s", "", None,
                  f"stepping {plain_step:.3g} s")
        bench.row(f"sensitivities: run with 2 ({backend})", sens, "s", "", None,
                  f"run with 2 sensitivities / run without: {sens / plain:.2f} "
                  f"(stepping {sens_step:.3g} s: {sens_step / plain_step:.2f})")
    med = {(b, k): v for (b, k, f), v in med.items() if f == "integrate_s"}
    p, s, c = med[("python", 0)], med[("python", 2)], med[("compiled", 0)]
    cs = med[("compiled", 2)]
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
    bench.row("fit c, k: cdyn fit (exact Jacobian, compiled)", exact_s, "s", "", None,
              f"{found.n_evaluations} runs; c = {est[0]:.5f} +- {se[0]:.2g}, "
              f"k = {est[1]:.5f} +- {se[1]:.2g}")
    bench.row("fit c, k: least_squares + compiled cdyn.run, FD", fd_s, "s", "", None,
              f"{fd_runs} runs; c = {fd[0]:.5f}, k = {fd[1]:.5f}; "
              f"|difference| / SE = {np.max(np.abs(fd - est) / se):.2g}; "
              f"ratio {fd_s / exact_s:.2f}")
    bench.figures["fit"] = {"plain_python_s": p, "sensitivities_s": s,
                            "plain_compiled_s": c, "sensitivities_compiled_s": cs,
                            "fit_s": exact_s,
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
