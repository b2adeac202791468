"""Drift controlled by default: `simulate.formulation: auto` projects a constrained run onto
its constraints after each step (in C on the compiled backend), `--formulation standard`
keeps its drift, and a run whose residuals end beyond 100x their tolerance says so.

The reference motion is the 3-link chain in joint angles, integrated here from Lagrange's
equations written out by hand (independent of cdyn's Cartesian model and of its code).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.helpers import cli_ok, read_result, write_spec

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from chain import chain_spec  # noqa: E402

N_LINKS, G = 3, 9.81
T_SHORT = 50.0


def joint_angle_reference(t_end: float, times: np.ndarray) -> np.ndarray:
    """Cartesian positions (len(times), 2N) of the chain from the angle equations
    M(theta) theta_ddot = F: M_ij = c_ij cos(theta_i - theta_j), c_ij = N - max(i, j),
    F_i = -sum_j c_ij sin(theta_i - theta_j) omega_j^2 - g (N - i) cos(theta_i)
    (Lagrange with T = 1/2 sum |v_k|^2, V = g sum y_k, unit masses and links)."""
    N = N_LINKS
    idx = np.arange(N)
    c = (N - np.maximum.outer(idx, idx)).astype(float)

    def rhs(_, s):
        th, om = s[:N], s[N:]
        d = np.subtract.outer(th, th)
        F = -(c * np.sin(d)) @ om ** 2 - G * (N - idx) * np.cos(th)
        return np.concatenate([om, np.linalg.solve(c * np.cos(d), F)])

    s0 = np.concatenate([np.full(N, -math.pi / 6), np.zeros(N)])
    sol = solve_ivp(rhs, (0.0, t_end), s0, method="DOP853", t_eval=times, rtol=1e-13,
                    atol=1e-14)
    assert sol.status == 0
    th = sol.y[:N].T
    out = np.empty((len(times), 2 * N))
    out[:, 0::2], out[:, 1::2] = np.cumsum(np.cos(th), 1), np.cumsum(np.sin(th), 1)
    return out


@pytest.fixture(scope="module")
def chain_runs(tmp_path_factory):
    """The chain over [0, T_SHORT] by default, with --formulation standard and with Radau."""
    folder = tmp_path_factory.mktemp("chain")
    spec = write_spec(folder, chain_spec(N_LINKS, t_end=T_SHORT, samples=501))
    runs = {}
    for name, extra in (("default", ()), ("standard", ("--formulation", "standard")),
                        ("radau", ("--method", "Radau"))):
        out = folder / f"{name}.h5"
        cli_ok("run", spec, "-o", out, "-q", *extra)
        runs[name] = read_result(out)
    runs["reference"] = joint_angle_reference(T_SHORT, runs["default"]["t"])
    return runs


def test_default_run_projects_on_the_compiled_backend(chain_runs):
    solver = chain_runs["default"]["solver"]
    assert solver["formulation"] == "projection"
    assert solver["formulation_requested"] == "auto"
    assert solver["drift_control"] == "projection"
    assert solver["backend"] == "compiled"
    # one projection per accepted step at least (and one per interpolated sample)
    assert solver["n_projections"] >= solver["n_steps"]
    assert solver["n_failed_projections"] == 0


@pytest.mark.parametrize("name", ["default", "radau"])
def test_projected_residuals_stay_near_rounding(chain_runs, name):
    run = chain_runs[name]
    # |phi| of unit-length links: far below the tolerance atol + rtol |q| ~ 1e-8
    assert np.max(np.abs(run["residuals"]["holonomic"])) < 1e-12
    assert np.max(np.abs(run["residuals"]["holonomic_rate"])) < 1e-12
    assert run["metrics"]["max_residual_ratio_holonomic"] < 1.0
    assert run["solver"]["residual_warning"] == ""


def test_projected_error_far_below_standard(chain_runs):
    ref = chain_runs["reference"]
    err_default = np.max(np.abs(chain_runs["default"]["q"] - ref))
    err_standard = np.max(np.abs(chain_runs["standard"]["q"] - ref))
    err_radau = np.max(np.abs(chain_runs["radau"]["q"] - ref))
    assert chain_runs["standard"]["solver"]["formulation"] == "standard"
    assert chain_runs["standard"]["solver"]["drift_control"] == "none"
    assert err_default < 1e-5
    assert err_radau < 1e-5
    assert err_default < err_standard / 10


def test_link_lengths_kept(chain_runs):
    q = chain_runs["default"]["q"]
    prev = np.zeros((len(q), 2))
    for k in range(N_LINKS):
        r = q[:, 2 * k:2 * k + 2]
        assert np.max(np.abs(np.hypot(*(r - prev).T) - 1.0)) < 1e-12
        prev = r


def test_standard_drift_is_warned_about(tmp_path):
    """The long standard run drifts (the shadow equation phi_ddot = 0); its summary and
    file say so, the default run's do not."""
    spec = write_spec(tmp_path, chain_spec(N_LINKS, t_end=700.0, samples=701))
    out = tmp_path / "std.h5"
    text = cli_ok("run", spec, "-o", out, "--formulation", "standard")
    assert "WARNING: constraint residuals beyond 100 x their tolerance" in text
    run = read_result(out)
    assert "phi[2]" in run["solver"]["residual_warning"]
    assert run["metrics"]["max_residual_ratio_holonomic"] > 100
    text = cli_ok("run", spec, "-o", tmp_path / "auto.h5")
    assert "WARNING" not in text


def test_residual_tolerance_from_its_definition(tmp_path):
    """tol = sum_j |d phi / d q_j| (atol + rtol max|q_j|) for the pendulum
    phi = x^2 + y^2 - L^2 (gradient (2x, 2y): |grad| <= 2 max|x|, 2 max|y| over the
    samples), computed by hand from the samples of the file."""
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.run.postprocess import residual_tolerances
    from cdyn.engine.spec.document import load_spec

    path = write_spec(tmp_path, """\
        cdyn: 1
        name: pendulum
        coordinates: [x, y]
        parameters: {g: 9.81, L: 2}
        forces: ["0", "-g"]
        constraints:
          holonomic: ["x**2 + y**2 - L**2"]
        initial:
          q: {x: 2, y: 0}
          q_dot: {x: 0, y: 0}
        simulate: {t_end: 3, rtol: 1e-9, atol: 1e-11}
        output: {samples: 33}
        """)
    out = tmp_path / "p.h5"
    cli_ok("run", path, "-o", out, "-q")
    res = read_result(out)
    q = res["q"]
    q_typ = np.max(np.abs(q), axis=0)
    expected = np.sum(2 * q_typ * (1e-11 + 1e-9 * q_typ))  # every sample is a scale sample
    model = LambdifiedModel(ConstrainedSystem(load_spec(path)))
    tol_phi, _ = residual_tolerances(model, model.p, res["t"], q, res["q_dot"], 1e-9, 1e-11)
    assert tol_phi[0] == pytest.approx(expected, rel=1e-12)
    assert res["solver"]["formulation"] == "projection"


def test_unconstrained_auto_is_standard(tmp_path):
    path = write_spec(tmp_path, """\
        cdyn: 1
        name: oscillator
        coordinates: [x]
        parameters: {k: 4}
        forces: ["-k*x"]
        initial:
          q: {x: 1}
          q_dot: {x: 0}
        simulate: {t_end: 2}
        """)
    out = tmp_path / "o.h5"
    cli_ok("run", path, "-o", out, "-q")
    solver = read_result(out)["solver"]
    assert solver["formulation"] == "standard"
    assert solver["drift_control"] == "none"
    assert "no constraints" in solver["formulation_reason"]


def test_lsoda_auto_says_constraints_are_not_enforced(tmp_path):
    spec = write_spec(tmp_path, chain_spec(2, t_end=1.0, samples=11))
    out = tmp_path / "l.h5"
    cli_ok("run", spec, "-o", out, "-q", "--method", "LSODA")
    solver = read_result(out)["solver"]
    assert solver["formulation"] == "standard"
    assert "NOT enforced" in solver["formulation_reason"]
