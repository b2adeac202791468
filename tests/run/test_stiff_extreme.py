"""Numerical stability on stiff and extreme cases (specs/stiff/, findings in its README).

One test (or a small group) per case of the study. Every expectation is independent of
cdyn's own numerics: closed-form solutions, the paper's reduced or explicit equations
integrated directly with scipy (written out by hand in ``tests/reference/solutions.py``,
not generated from the spec),
conservation laws, the IVP Test Set's reference solution, or the agreement of two
different methods at tight tolerance. Known engine bugs are pinned by tests with the
correct expectation marked ``xfail(strict=True)`` (reason "BUG: ..."): they start passing,
and must then be un-marked, when the bug is fixed.

The reference functions (``ref_*``) are shared with ``specs/stiff/measure.py``, which
produces the README's findings table.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from cdyn.engine.run.simulate import RunRequest, run, simulate
from cdyn.engine.spec.document import load_spec
from tests.helpers import STIFF_SPECS
from tests.reference.solutions import (
    CARAXIS_T3,
    loglog_slope,
    psi_ex10b,
    psi_ex12,
    ref_ex01,
    ref_ex02,
    ref_ex03,
    ref_ex06b,
    ref_ex06c,
    ref_ex06d,
    ref_rank_loss,
    ref_stiff_spring,
    ref_strong_damping,
)


def spec(name: str, **overrides):
    return load_spec(STIFF_SPECS / f"{name}.yaml", {k: str(v) for k, v in overrides.items()})


def sim(name: str, overrides: dict | None = None, **request):
    """simulate() one shipped spec (nothing written); request = RunRequest fields."""
    return simulate(spec(name, **(overrides or {})), RunRequest(**request))


def arrays(s):
    return np.asarray(s.data["t"]), np.asarray(s.data["q"]), np.asarray(s.data["q_dot"])


# --- 1. stiff spring -------------------------------------------------------------------
def test_stiff_spring_auto_picks_radau_and_dop853_is_stiff_bound():
    """Measured (rtol 1e-6, atol 1e-9, t = 20): Radau 200 steps, DOP853 3718 steps
    (ratio 18.6), DOP853 stiffness indicator ~1.0 (steps at the stability boundary)."""
    auto = sim("stiff_spring")
    assert auto.traj.status == "ok"
    assert auto.solver_info["method"] == "Radau"
    assert any("auto: stiff" in n for n in auto.notes)
    dop = sim("stiff_spring", method="DOP853")
    assert dop.traj.status == "ok"
    assert dop.solver_info["stiff_bound"] is True
    assert dop.solver_info["stiffness_indicator"] > 0.6
    assert auto.solver_info["stiff_bound"] is False
    ratio = dop.traj.n_steps / auto.traj.n_steps
    assert ratio > 10, ratio
    # Accuracy: both agree with an independent Radau integration of Eq. (5) at rtol 1e-12.
    t, q_auto, _ = arrays(auto)
    q_ref = ref_stiff_spring(t)
    assert np.abs(q_auto - q_ref).max() < 2e-5
    assert np.abs(arrays(dop)[1] - q_ref).max() < 2e-6
    assert auto.metrics["max_abs_holonomic"] < 1e-5


# Regression, was a strict xfail: with an undamped stiff spring (c = 0, fast mode ~
# 1414 rad/s on the imaginary axis) method auto says 'not stiff' (it tests max|Re lambda| only)
# and picks DOP853, whose own stiffness check then flags the run stiff_bound and advises 'Use
# method: Radau (or auto)'; auto and the stiff-bound check must not contradict each other
def test_auto_never_resolves_to_a_stiff_bound_explicit_run():
    s = sim("stiff_spring", {"c": 0})
    assert s.traj.status == "ok"
    assert not (s.solver_info["method"] in ("DOP853", "RK45") and s.solver_info["stiff_bound"])


# --- 2. strongly damped ----------------------------------------------------------------
def test_strong_damping_closed_form_and_step_ratio():
    """zeta = 5000. Measured: Radau 27 steps, DOP853 15645 (ratio ~580), both on the closed
    form to 1e-11 in position."""
    auto = sim("strong_damping")
    assert auto.solver_info["method"] == "Radau"
    assert auto.traj.status == "ok"
    t, q, qd = arrays(auto)
    q_ref, qd_ref = ref_strong_damping(t)
    assert np.abs(q - q_ref).max() < 1e-10
    assert np.abs(qd - qd_ref).max() < 1e-11
    dop = sim("strong_damping", method="DOP853")
    assert dop.traj.status == "ok"
    assert dop.solver_info["stiff_bound"] is True
    assert dop.traj.n_steps > 200 * auto.traj.n_steps, (dop.traj.n_steps, auto.traj.n_steps)
    t, q, qd = arrays(dop)
    assert np.abs(q - ref_strong_damping(t)[0]).max() < 1e-9
    # Velocity: the noise of a stability-bound explicit run, ~40 atol (atol = 1e-9).
    assert np.abs(qd - ref_strong_damping(t)[1]).max() < 2e-7


# --- 3. Example 2 near the singular point ------------------------------------------------
@pytest.mark.parametrize("method,tol", [("DOP853", 2e-7), ("Radau", 1e-8)])
def test_ex02_near_singular_point_matches_eq35(method, tol):
    """g = 0.2499: the orbit passes the near-singular vertex (|A| = 0.014) at t = pi/2;
    it is integrated accurately (no garbage behind an 'ok')."""
    s = sim("ex02_near_singular", method=method, t_end=4.0)
    assert s.traj.status == "ok"
    t, q, _ = arrays(s)
    grad = s.data["invariants"][:, 0]
    assert grad.min() < 0.02  # it does pass close to A = 0
    assert abs(t[grad.argmin()] - math.pi / 2) < 0.01
    assert s.metrics["max_abs_holonomic"] < 1e-8
    assert np.abs(q - ref_ex02(t)).max() < tol


def test_ex02_as_g_tends_to_quarter_error_grows_but_stays_small():
    """g = 1/4: the singular point lies on the constraint at t = pi/2. Measured at t = 4:
    DOP853 error ~1e-5 (vs 1e-9 at g = 0.2499), Radau ~1e-7: the amplification shows in the
    error, not in the residual, and the two methods still agree."""
    t_end = 4.0
    errs = {}
    for method in ("DOP853", "Radau"):
        s = sim("ex02_near_singular", {"g": 0.25}, method=method, t_end=t_end)
        assert s.traj.status == "ok"
        t, q, _ = arrays(s)
        errs[method] = np.abs(q - ref_ex02(t, g=0.25)).max()
        assert s.metrics["max_abs_holonomic"] < 1e-8
    assert errs["DOP853"] < 1e-3 and errs["Radau"] < 1e-5, errs


def test_ex02_at_singular_point_fails():
    s = sim("ex02_at_singular")
    assert s.traj.status == "failed"
    assert s.exit_code == 3
    assert s.solver_info["rank_A_initial"] == 0
    assert abs(s.traj.t_last - math.pi / 2) < 1e-12


# Regression, was a strict xfail: a run started at Example 2's singular point (A = 0,
# rank 0 < m = 1, with phi_ddot != 0) fails with 'Required step size is less than spacing
# between numbers' and the note 'redundant constraints (handled by the Moore-Penrose inverse)';
# the diagnosis should say that the constraint gradient vanishes (rank 0) and that no
# acceleration satisfies the constraint
def test_ex02_at_singular_point_diagnosis_names_the_singularity():
    s = sim("ex02_at_singular")
    text = " ".join([s.traj.message, *s.notes]).lower()
    assert "redundant" not in text
    assert "rank" in s.traj.message.lower() or "singular" in s.traj.message.lower()


# --- 4. Example 3, high powers -----------------------------------------------------------
def test_ex03_high_powers_accuracy():
    """p = 11, s = 6, r = 8: DOP853 at rtol 1e-12 and Radau at 1e-10 both agree with an
    independent integration of Eq. (45); energy conserved."""
    t_end = 5.0
    dop = sim("ex03_high_powers", method="DOP853", rtol=1e-12, atol=1e-14, t_end=t_end)
    rad = sim("ex03_high_powers", method="Radau", rtol=1e-10, atol=1e-12, t_end=t_end)
    t, q_dop, _ = arrays(dop)
    q_ref = ref_ex03(t)
    assert dop.traj.status == rad.traj.status == "ok"
    assert np.abs(q_dop - q_ref).max() < 1e-9
    assert np.abs(arrays(rad)[1] - q_ref).max() < 1e-7
    assert np.abs(q_dop).max() > 2  # the orbit reaches the high-power region
    for s in (dop, rad):
        assert s.metrics["max_rel_drift_energy"] < 1e-8
        assert s.metrics["max_abs_holonomic"] < 1e-7


# --- 5. rank loss along the trajectory ---------------------------------------------------
def test_rank_loss_dop853_stops_at_the_tangency():
    """The circles become tangent at t = 1; DOP853 is accurate up to it and stops there."""
    s = sim("rank_loss_tangent_cylinders")
    assert s.solver_info["rank_A_initial"] == 2
    assert s.traj.status == "failed"
    assert abs(s.traj.t_last - 1.0) < 1e-4
    t, q, qd = arrays(s)
    q_ref, qd_ref = ref_rank_loss(t)
    assert np.abs(q - q_ref).max() < 1e-8
    assert np.abs(qd - qd_ref).max() < 1e-6


# Regression, was a strict xfail: when rank A drops from 2 to 1 along the motion
# (tangent circles at t = 1) the run stops with 'Required step size is less than spacing between
# numbers' at t = 0.99999...; the message should say that A lost rank (which constraints) there
def test_rank_loss_failure_names_the_rank_drop():
    s = sim("rank_loss_tangent_cylinders")
    assert s.traj.status == "failed"
    assert "rank" in s.traj.message.lower()


# Regression, was a strict xfail: RK45 (standard) crosses the rank drop at t = 1 and
# reports 'ok' on the wrong intersection branch: y_dot jumps from +1 to -1 (an impulse no finite
# constraint force gives), q is off the closed form by 1.73 after t = 1, residuals ~1e-10
def test_rank_loss_ok_means_the_smooth_solution():
    s = sim("rank_loss_tangent_cylinders", method="RK45")
    if s.traj.status == "ok":
        t, q, _ = arrays(s)
        assert np.abs(q - ref_rank_loss(t)[0]).max() < 1e-6
    else:
        assert "rank" in s.traj.message.lower()


# --- 6. redundant constraints ------------------------------------------------------------
@pytest.mark.parametrize("method,formulation", [("DOP853", "standard"),
                                                ("DOP853", "constraint-velocity"),
                                                ("LSODA", "standard")])
def test_redundant_duplicate_equals_example1(method, formulation):
    s = sim("redundant_duplicate", method=method, formulation=formulation)
    assert s.traj.status == "ok"
    assert s.solver_info["rank_A_initial"] == 1 and s.solver_info["m"] == 3
    assert any("rank A = 1 < m = 3" in n for n in s.notes)
    t, q, qd = arrays(s)
    q_ref, qd_ref = ref_ex01(t)
    tol = 1e-8 if method == "DOP853" else 1e-6
    assert np.abs(q - q_ref).max() < tol
    assert np.abs(qd - qd_ref).max() < tol


def test_redundant_dependent_ex06b_dop853_matches_reduced_motion():
    """Rank 2 of 3 on the manifold only: DOP853 gets the motion right (to 1e-9) but needs
    ~100x the steps of the non-redundant Example 6B (measured 21281 vs 186)."""
    s = sim("redundant_dependent_ex06b", method="DOP853")
    assert s.traj.status == "ok"
    t, q, _ = arrays(s)
    assert np.abs(q - ref_ex06b(t)).max() < 1e-8


def test_redundant_dependent_ex06d_matches_closed_form():
    for method in ("DOP853", "LSODA"):
        s = sim("redundant_dependent_ex06d", method=method)
        assert s.traj.status == "ok"
        t, q, _ = arrays(s)
        assert np.abs(q - ref_ex06d(t)).max() < 1e-9


# Regression, was a strict xfail: constraints dependent only on the manifold (Ex. 6B
# plus its integral, Eq. 96): once the drift exceeds RANK_RCOND*|A| = 1e-10 the SVD path treats
# A as rank 3 = n (no degree of freedom left) and q'' = A^-1 b ignores the forces; RK45 reports
# 'ok' with a trajectory O(1) off the true motion (at rtol 1e-8: error 1.14 by t = 4, residuals
# 7e-7; at the spec's rtol 1e-10 from t ~ 2.9 on)
def test_redundant_dependent_ex06b_rk45_ok_means_right():
    s = sim("redundant_dependent_ex06b", method="RK45", rtol=1e-8, atol=1e-10, t_end=4.0)
    if s.traj.status == "ok":
        t, q, _ = arrays(s)
        assert np.abs(q - ref_ex06b(t)).max() < 1e-6


# Regression, was a strict xfail: Radau/BDF stop at t = 0 with 'array must not
# contain infs or NaNs' on redundant_dependent_ex06b: the analytic Jacobian is derived from the
# symbolic K^-1 = adj(K)/det(K) (det K is not identically 0) and is 0/0 on the manifold, where
# det K = 0; no fallback to finite differences
def test_redundant_dependent_ex06b_radau_runs():
    s = sim("redundant_dependent_ex06b", method="Radau", t_end=2.0)
    assert s.traj.status == "ok", s.traj.message
    t, q, _ = arrays(s)
    assert np.abs(q - ref_ex06b(t)).max() < 1e-7


# Regression, was a strict xfail: Example 6C's Pfaffian pair plus its two integrals
# (m = 4, rank 2 on the manifold): DOP853 stops at t = 0.0125 with 'the acceleration is not
# finite' after q ~ 1e13 (off-manifold stage states make A numerically rank 3 and q'' = A^+ b
# explodes); the motion is the 1-DOF one of Example 6C
def test_redundant_dependent_ex06c_matches_reduced_motion():
    s = sim("redundant_dependent_ex06c", method="DOP853", t_end=5.0)
    assert s.traj.status == "ok", s.traj.message
    t, q, _ = arrays(s)
    assert np.abs(q - ref_ex06c(t)).max() < 1e-7


# --- 7. velocity-nonlinear nonholonomic constraints over a long run ----------------------
PSI = {"nonholonomic_quadratic_ex10b": psi_ex10b, "nonholonomic_quadratic_ex12": psi_ex12}
PSI_BOUND = {"DOP853": 1e-7, "RK45": 1e-7, "Radau": 1e-8, "BDF": 1e-6, "LSODA": 1e-6}


@pytest.mark.parametrize("method", list(PSI_BOUND))
@pytest.mark.parametrize("name", list(PSI))
def test_nonholonomic_quadratic_psi_stays_small(name, method):
    """psi recomputed from the stored states (not the engine's residual). Measured at
    t = 100: 1e-11 (ex12) .. 3e-7 (ex10b BDF)."""
    s = sim(name, method=method, t_end=100.0)
    assert s.traj.status == "ok"
    _, q, qd = arrays(s)
    psi = PSI[name](q, qd)
    assert np.abs(psi).max() < PSI_BOUND[method]
    np.testing.assert_allclose(s.data["nonholonomic"][:, 0], psi, rtol=0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("method", list(PSI_BOUND))
@pytest.mark.parametrize("name", list(PSI))
def test_nonholonomic_quadratic_full_horizon(name, method):
    """The specs' full horizons (t = 500 for ex10b, 200 for ex12), standard and
    constraint-velocity; constraint-velocity keeps psi at machine precision."""
    for formulation, bound in (("standard", 10 * PSI_BOUND[method]),
                               ("constraint-velocity", 1e-12)):
        s = sim(name, method=method, formulation=formulation)
        assert s.traj.status == "ok"
        _, q, qd = arrays(s)
        assert np.abs(PSI[name](q, qd)).max() < bound * max(1.0, np.abs(qd).max())


# --- 8. long horizon ---------------------------------------------------------------------
def _long_horizon(tmp_path, formulation):
    out = tmp_path / f"{formulation}.h5"
    res = run(spec("long_horizon_ex01"), out, RunRequest(formulation=formulation),
              progress=False)
    assert res.status == "ok"
    with h5py.File(out, "r") as f:
        return {"t": f["t"][()], "q": f["q"][()], "phi": f["residuals/holonomic"][:, 0],
                "phi_dot": f["residuals/holonomic_rate"][:, 0], "E": f["invariants/E"][()]}


def test_long_horizon_standard_drift_grows_like_the_shadow_equation(tmp_path):
    """Standard formulation, paper settings, t = 2000: |phi| grows superlinearly (fitted
    exponent measured 1.32 Python backend, 1.79 compiled; a random walk in phi_dot gives
    1.5), to far above the tolerance."""
    d = _long_horizon(tmp_path, "standard")
    k_phi = loglog_slope(d["t"], d["phi"])
    assert 1.0 < k_phi < 2.5, k_phi
    assert np.abs(d["phi"]).max() > 1000 * 2.5e-13
    # The motion itself (x2 and the energy-like E) against the reduced Eq. (24).
    q_ref, qd_ref = ref_ex01(d["t"])
    assert np.abs(d["q"][:, 1] - q_ref[:, 1]).max() < 2e-5


@pytest.mark.slow
def test_long_horizon_constraint_velocity_drifts_far_slower(tmp_path):
    """Measured: constraint-velocity |phi| ~ t^0.75 to 5e-12 (phi_dot ~1e-17), standard
    ~ t^1.3..1.8 to 5e-10..4e-9; global errors ~ t^2 (phase), 2e-8 vs 5e-7..3e-6."""
    std = _long_horizon(tmp_path, "standard")
    cv = _long_horizon(tmp_path, "constraint-velocity")
    k_std, k_cv = loglog_slope(std["t"], std["phi"]), loglog_slope(cv["t"], cv["phi"])
    assert k_cv < 1.2 < k_std, (k_cv, k_std)
    assert np.abs(cv["phi"]).max() * 30 < np.abs(std["phi"]).max()
    assert np.abs(cv["phi_dot"]).max() < 1e-15
    q_ref, qd_ref = ref_ex01(cv["t"])
    E_ref = (qd_ref**2).sum(axis=1) / 2 + (q_ref[:, 0] ** 2 - q_ref[:, 1] ** 2) / 2
    err_cv = np.abs(cv["E"] - E_ref)
    err_std = np.abs(std["E"] - E_ref)
    assert err_cv.max() < 1e-7 and err_cv.max() < err_std.max()


# --- 9. scale of values ------------------------------------------------------------------
@pytest.mark.parametrize("s_unit,mu,atol", [(1.0, 1.0, 1e-12), (1e8, 1e-8, 1e-4),
                                            (1e-8, 1e8, 1e-20)])
def test_car_axis_matches_ivp_test_set_at_every_scale(s_unit, mu, atol):
    """Lengths x s, masses x mu (mass 5e-4 mu): with atol scaled like the state the run is
    scale-invariant (measured: the same 431 steps; scaling by non-powers of two rounds
    differently, so the step counts are compared within a margin) and matches the test
    set's reference."""
    s = sim("car_axis_scaled", {"s": s_unit, "mu": mu}, method="DOP853", atol=atol)
    assert s.traj.status == "ok"
    y = np.concatenate([arrays(s)[1][-1], arrays(s)[2][-1]]) / s_unit
    assert abs(arrays(s)[0][-1] - 3.0) < 1e-12
    assert np.abs(y[:4] - CARAXIS_T3[:4]).max() < 1e-9
    assert np.abs(y[4:] - CARAXIS_T3[4:]).max() < 1e-8
    assert s.metrics["max_abs_holonomic"] / s_unit**2 < 1e-9
    base = sim("car_axis_scaled", method="DOP853")
    assert abs(s.traj.n_steps - base.traj.n_steps) <= 0.05 * base.traj.n_steps + 2


@pytest.mark.slow
# Regression, was a strict xfail: (performance) a Python-backend RK45 run of
# car_axis_scaled integrates in ~2.4 s and then spends ~105 s in the stiffness check deriving
# the symbolic Jacobian of Eq. (5) (n = 4, sqrt definitions), outside max_wall_time and not
# counted in setup_s; Radau/BDF/LSODA pay the same ~105 s before their first step
def test_car_axis_rk45_total_time_is_dominated_by_integration():
    s = sim("car_axis_scaled", method="RK45")
    assert s.traj.status == "ok"
    y = np.concatenate([arrays(s)[1][-1], arrays(s)[2][-1]])
    assert np.abs(y - CARAXIS_T3).max() < 1e-7
    info = s.solver_info
    assert info["total_s"] < 3 * info["integrate_s"] + 10, info


def test_car_axis_unscaled_atol_is_reported():
    """Regression: lengths of 1e-8 with the spec's atol = 1e-12 ran "ok" with no
    word that atol, not rtol, set the accuracy (error ~1e-5 relative to s). The run now
    notes it; with atol scaled to the values (1e-20) it does not."""
    loose = sim("car_axis_scaled", {"s": 1e-8, "mu": 1e8}, method="DOP853")
    scaled = sim("car_axis_scaled", {"s": 1e-8, "mu": 1e8}, method="DOP853", atol=1e-20)
    assert loose.traj.status == scaled.traj.status == "ok"
    y = np.concatenate([arrays(loose)[1][-1], arrays(loose)[2][-1]]) / 1e-8
    assert np.abs(y - CARAXIS_T3).max() > 1e-7  # the loose run really is inaccurate
    assert any("controlled by atol alone" in n for n in loose.notes)
    assert not any("controlled by atol alone" in n for n in scaled.notes)


def test_audit_flags_a_run_that_stepped_across_the_rank_loss(monkeypatch):
    """Regression: the C drivers do not watch the rank of A, so a compiled run
    that steps across the tangency reports "ok" on the wrong branch. The audit of its
    samples (a velocity jump, then a Python replay of that interval) turns it into a
    failure there. The wrong-branch trajectory is produced for real: an RK45 run with the
    Python driver's rank monitor switched off (it lands on the y_dot = -1 branch)."""
    import cdyn.engine.numeric.dynamics as dynamics_module
    from cdyn.engine.integrate.audits import audit_rank
    from cdyn.engine.integrate.trajectory import CauseKind

    with monkeypatch.context() as patch:
        patch.setattr(dynamics_module, "RANK_LOSS_RCOND", 0.0)
        # The standard formulation (no projection to fail at the tangency first).
        wrong = sim("rank_loss_tangent_cylinders", method="RK45", backend="python",
                    formulation="standard")
    assert wrong.traj.status == "ok"
    t, q, _ = arrays(wrong)
    assert np.abs(q - ref_rank_loss(t)[0]).max() > 1.0  # really on the wrong branch
    formulation = _formulation_for(wrong)
    audit_rank(formulation, wrong.traj, rtol=1e-10, atol=1e-12, method="RK45")
    assert wrong.traj.status == "failed"
    assert wrong.traj.cause is not None and wrong.traj.cause.kind is CauseKind.RANK_LOSS
    assert "lost rank" in wrong.traj.message
    assert 0.98 <= wrong.traj.t_last < 1.0 and max(wrong.traj.t) < 1.0


def _formulation_for(s):
    """A standard formulation on the spec's model with the run's rank calibration."""
    from cdyn.engine.formulations import FORMULATIONS
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.dynamics import ConstrainedDynamics
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    model = LambdifiedModel(ConstrainedSystem(s.spec))
    dynamics = ConstrainedDynamics(model, model.p)
    dynamics.calibrate_rank(s.traj.t[0], np.asarray(s.traj.q[0]),
                            np.asarray(s.traj.q_dot[0]))
    return FORMULATIONS["standard"](dynamics)


def test_audit_leaves_smooth_runs_alone():
    """No false alarm on runs with fast but smooth velocity changes: the stiff spring and
    the strong damping transient (compiled backend, default settings)."""
    for name in ("stiff_spring", "strong_damping", "ex02_near_singular"):
        s = sim(name)
        assert s.traj.status == "ok", (name, s.traj.message)


def test_redundant_dependent_ex06b_constraint_velocity_keeps_the_start_rank():
    """Regression: constraint-velocity chose its dependent velocities at the
    numerical rank of J, which the drift raises to 3 off the manifold; at t ~ 2.8 BDF took
    all three velocities as dependent (no degree of freedom left) and reported "ok" 0.7 off
    the motion, after 2070 re-partitions. The partition now keeps the start rank 2."""
    s = sim("redundant_dependent_ex06b", method="BDF", formulation="constraint-velocity",
            t_end=8.0)
    assert s.traj.status == "ok", s.traj.message
    t, q, _ = arrays(s)
    assert np.abs(q - ref_ex06b(t)).max() < 1e-6
    assert len(s.solver_info["dependent_velocities"].split(",")) == 2


@pytest.mark.parametrize("method", ["BDF", "LSODA"])
def test_redundant_dependent_ex06d_constraint_velocity_does_not_thrash(method):
    """Regression: from |z_dot| > 5 on, J's velocity-quadratic rows make
    sigma_min(J_D) < 0.1 sigma_max(J) for the only possible dependent set (x_dot, y_dot),
    and constraint-velocity restarted the integrator after every step (BDF: 20,374 times,
    20,400 steps, error 4e-4, reported "ok"). It now re-partitions only when column
    pivoting would choose another set."""
    s = sim("redundant_dependent_ex06d", method=method, formulation="constraint-velocity")
    assert s.traj.status == "ok"
    t, q, _ = arrays(s)
    assert np.abs(q - ref_ex06d(t)).max() < 1e-9
    assert s.solver_info["n_repartitions"] == 0 and s.traj.n_steps < 200
