"""Dependent and redundant constraint sets on the compiled backend (csrc/uk_rank.c).

C solves them at the rank r0 calibrated at the start, with the Python backend's rule (a
rank below r0 or one that rises above it stops the run, and so does a rank margin below
RANK_LOSS_RCOND at an accepted state). Each run is compared with an independent reference
(a closed form, or a reduced equation written out by hand and integrated tightly:
tests/reference/solutions.py) and with the Python backend's trajectory, to tolerances
(the two backends' SVDs round differently, so their step sequences separate at the
rounding level).
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.integrate.trajectory import CauseKind
from cdyn.engine.run.simulate import RunRequest, run, simulate
from cdyn.engine.spec.document import load_spec
from tests.helpers import STIFF_SPECS
from tests.reference.solutions import (
    ref_ex01,
    ref_ex06b,
    ref_ex06c,
    ref_ex06d,
    ref_parallelogram,
    ref_slider_crank,
)

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def sim(name: str, backend: str, overrides: dict | None = None, **request):
    spec = load_spec(STIFF_SPECS / f"{name}.yaml", {k: str(v) for k, v in
                                                     (overrides or {}).items()})
    s = simulate(spec, RunRequest(backend=backend, **request))
    assert s.solver_info["backend"] == backend, s.solver_info["backend_note"]
    return s


def arrays(s):
    return np.asarray(s.data["t"]), np.asarray(s.data["q"]), np.asarray(s.data["q_dot"])


#: spec -> (reference q(t), rank at the start, m, t_end of the comparison, tolerance on q).
CASES = {
    "redundant_duplicate": (lambda t: ref_ex01(t)[0], 1, 3, 20.0, 1e-8),
    "redundant_dependent_ex06b": (ref_ex06b, 2, 3, 20.0, 1e-8),
    "redundant_dependent_ex06c": (ref_ex06c, 2, 4, 5.0, 1e-7),
    "redundant_dependent_ex06d": (ref_ex06d, 2, 4, 20.0, 1e-9),
    "redundant_parallelogram": (lambda t: ref_parallelogram(t)[0], 3, 4, 4.0, 1e-8),
    "redundant_slider_crank": (lambda t: ref_slider_crank(t)[0], 3, 4, 4.0, 1e-8),
}


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("formulation", ["standard", "projection"])
def test_dependent_set_runs_compiled_and_matches_reference_and_python(name, formulation):
    """A dependent set no longer falls back to Python: the compiled run is chosen, follows
    the reference motion and the Python backend's trajectory, with the rank note."""
    ref, rank, m, t_end, tol = CASES[name]
    cc = sim(name, "compiled", method="DOP853", formulation=formulation, t_end=t_end)
    py = sim(name, "python", method="DOP853", formulation=formulation, t_end=t_end)
    for s in (cc, py):
        assert s.traj.status == "ok", s.traj.message
        assert s.solver_info["rank_A_initial"] == rank and s.solver_info["m"] == m
        assert any(f"rank A = {rank} < m = {m}" in n for n in s.notes)
        t, q, _ = arrays(s)
        assert t[-1] == t_end
        drift = 3e-6 if name == "redundant_slider_crank" and formulation == "standard" \
            else 0.0  # driven kinematics: standard's drift grows linearly (noted as such)
        assert np.abs(q - ref(t)).max() < tol + drift, s.solver_info["backend"]
    np.testing.assert_array_equal(arrays(cc)[0], arrays(py)[0])
    np.testing.assert_allclose(arrays(cc)[1], arrays(py)[1], rtol=0, atol=2 * tol + 1e-6 *
                               (name == "redundant_slider_crank" and formulation == "standard"))
    # same method and control: the step counts agree closely
    assert abs(cc.traj.n_steps - py.traj.n_steps) <= 0.03 * py.traj.n_steps + 3


@pytest.mark.parametrize("method", ["RK45", "Radau"])
def test_dependent_sets_run_compiled_with_rk45_and_radau(method):
    """Every compiled method solves at the calibrated rank (Radau's finite-difference
    Jacobian and Newton iterations included)."""
    for name in ("redundant_dependent_ex06b", "redundant_parallelogram"):
        ref, _, _, _, _ = CASES[name]
        s = sim(name, "compiled", method=method, t_end=2.0)
        assert s.traj.status == "ok", s.traj.message
        t, q, _ = arrays(s)
        assert np.abs(q - ref(t)).max() < 1e-7


def test_parallelogram_velocities_match_the_pendulum():
    s = sim("redundant_parallelogram", "compiled")  # the spec's settings: t = 10, auto
    assert s.traj.status == "ok", s.traj.message
    t, q, qd = arrays(s)
    q_ref, qd_ref = ref_parallelogram(t)
    assert np.abs(q - q_ref).max() < 1e-8
    assert np.abs(qd - qd_ref).max() < 1e-7


def test_constraint_velocity_on_a_dependent_set_runs_compiled():
    s = sim("redundant_dependent_ex06b", "compiled", method="DOP853",
            formulation="constraint-velocity", t_end=5.0)
    assert s.traj.status == "ok", s.traj.message
    t, q, _ = arrays(s)
    assert np.abs(q - ref_ex06b(t)).max() < 1e-8


@pytest.mark.parametrize("method", ["DOP853", "RK45", "Radau"])
def test_rank_loss_of_a_dependent_set_stops_as_on_python(method):
    """The parallelogram pushed through a collinear position (w0 = 8: th reaches 0 or pi,
    where rank A drops from 3 to 2): the compiled run stops where the Python one does,
    with the same rank-loss diagnosis, and keeps no sample past it."""
    runs = [sim("redundant_parallelogram", b, {"w0": 8}, method=method,
                formulation="standard", t_end=2.0) for b in ("python", "compiled")]
    for s in runs:
        assert s.traj.status == "failed"
        assert s.traj.cause is not None and s.traj.cause.kind is CauseKind.RANK_LOSS
        assert "lost rank" in s.traj.message and "sigma_3/sigma_1" in s.traj.message
        assert "constraints.holonomic[0], constraints.holonomic[1]" in s.traj.message
        t, q, _ = arrays(s)
        # the crank is collinear with the frame there: |y1| = |l sin(th)| is small
        assert abs(q[-1, 1]) < 0.1 and max(t) <= s.traj.t_last
    py, cc = runs
    # within a few steps of each other (steps there are ~1e-4 long)
    assert abs(py.traj.t_last - cc.traj.t_last) < 1e-3


def test_rank_rise_of_a_dependent_set_stops_as_on_python():
    """Example 6B + Eq. (96) at loose tolerances: the drift lifts the third singular value
    of A above REDUNDANT_RCOND; both backends stop with 'the rank of A rose'."""
    runs = [sim("redundant_dependent_ex06b", b, method="DOP853", formulation="standard",
                rtol=1e-5, atol=1e-7) for b in ("python", "compiled")]
    for s in runs:
        assert s.traj.status == "failed"
        assert s.traj.cause is not None and s.traj.cause.kind is CauseKind.RANK_LOSS
        assert "the rank of A rose from 2" in s.traj.message
    assert abs(runs[0].traj.t_last - runs[1].traj.t_last) < 1e-3


def test_singular_start_still_runs_on_python_with_its_reason():
    s = simulate(load_spec(STIFF_SPECS / "ex02_at_singular.yaml", {}), RunRequest())
    assert s.solver_info["backend"] == "python"
    assert "no solution there" in s.solver_info["backend_note"]
    assert s.traj.status == "failed"


def test_tangent_cylinders_rank_loss_still_diagnosed_on_compiled():
    """A full-rank start that loses rank along the way: C does not watch the margin of a
    full-rank set; the replay of the failure (or the audit) still names the rank loss."""
    s = sim("rank_loss_tangent_cylinders", "compiled", method="DOP853",
            formulation="standard")
    assert s.traj.status == "failed"
    assert s.traj.cause is not None and s.traj.cause.kind is CauseKind.RANK_LOSS
    assert 0.99 < s.traj.t_last < 1.0


def test_rank_audit_is_recorded_as_structured_data(tmp_path):
    """The solver record says what the audit did: a dependent set is not audited (C tested
    its margin at every accepted state); a smooth full-rank run is examined, with no
    suspect interval and no replay; the result file holds the same as JSON."""
    dependent = sim("redundant_parallelogram", "compiled", t_end=2.0)
    audit = dependent.solver_info["rank_audit"]
    assert audit["applied"] is False and "dependent set" in audit["skipped"]
    smooth = sim("rank_loss_tangent_cylinders", "compiled", t_end=0.5)
    assert smooth.traj.status == "ok"
    assert smooth.solver_info["rank_audit"] == {"applied": True, "skipped": "",
                                                "suspects": 0, "replayed": [],
                                                "rank_loss_at": None}
    out = tmp_path / "run.h5"
    run_spec = load_spec(STIFF_SPECS / "rank_loss_tangent_cylinders.yaml", {})
    # in five checkpointed segments: the record covers all of them
    run(run_spec, out, RunRequest(backend="compiled", t_end=0.5), progress=False,
        checkpoint_every=0.1)
    with h5py.File(out, "r") as f:
        assert json.loads(f["solver"].attrs["rank_audit"]) == {
            "applied": True, "skipped": "", "suspects": 0, "replayed": [],
            "rank_loss_at": None}
