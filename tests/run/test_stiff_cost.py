"""The cost of stiff small systems on the compiled backend: no Python replay where nothing
jumped, and no step-count cliff of the C Radau at tight tolerances.

Expectations come from closed forms (strong damping: u'' + c u' + k u = 0) and the
independent references of ``tests/reference/solutions.py``, never from cdyn itself.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.run.request import RunRequest
from cdyn.engine.run.simulate import simulate
from tests.reference.solutions import ref_stiff_spring, ref_strong_damping
from tests.run.test_stiff_extreme import spec


def _run(name, overrides=None, **request):
    s = simulate(spec(name, **(overrides or {})), RunRequest(**request))
    return s, np.asarray(s.data["t"]), np.asarray(s.data["q"]), np.asarray(s.data["q_dot"])


def test_strong_damping_initial_layer_is_not_replayed():
    """specs/stiff/strong_damping.yaml: u_dot falls from 0 to -k/c u within ~1/c = 1e-4 s,
    inside the first sample interval, which the rank audit's velocity-jump test flags.
    A = [1, -1] is constant, so no rank can be lost there: the compiled run is not
    replayed in Python (solver field audit_replays = 0) and matches the closed form."""
    s, t, q, q_dot = _run("strong_damping", backend="compiled")
    assert s.traj.status == "ok", s.traj.message
    assert s.solver_info["backend"] == "compiled"
    assert s.solver_info["audit_replays"] == 0
    q_ref, q_dot_ref = ref_strong_damping(t)
    assert np.abs(q - q_ref).max() < 1e-9
    # the initial layer is resolved: u_dot near -k u / c = -1e-4 after it
    assert np.abs(q_dot - q_dot_ref).max() < 1e-7


def test_velocity_jump_near_a_rank_loss_is_still_replayed(monkeypatch):
    """The skip is only for intervals far from a rank loss: on the tangent cylinders (rank
    2 -> 1 at t = 1) a run that steps across the tangency is still replayed and fails
    there (a wrong-branch run made for real, as in test_stiff_extreme)."""
    import cdyn.engine.numeric.dynamics as dynamics_module
    from cdyn.engine.integrate.audits import audit_rank
    from tests.run.test_stiff_extreme import _formulation_for

    with monkeypatch.context() as patch:
        patch.setattr(dynamics_module, "RANK_LOSS_RCOND", 0.0)
        wrong, *_ = _run("rank_loss_tangent_cylinders", method="RK45", backend="python",
                         formulation="standard")
    assert wrong.traj.status == "ok"
    audit = audit_rank(_formulation_for(wrong), wrong.traj, rtol=1e-10, atol=1e-12,
                       method="RK45")
    assert audit.applied and len(audit.replayed) >= 1 and audit.rank_loss_at is not None
    assert wrong.traj.status == "failed" and "lost rank" in wrong.traj.message


def test_stiff_spring_is_not_replayed():
    """A = [1, -x2, 0] has sigma >= 1 everywhere: the stiff spring's fast relative mode
    never triggers a replay."""
    s, t, q, _ = _run("stiff_spring", backend="compiled")
    assert s.traj.status == "ok"
    assert s.solver_info["audit_replays"] == 0
    assert np.abs(q - ref_stiff_spring(t)).max() < 1e-3


def test_radau_has_no_step_cliff_at_tight_tolerances():
    """The compiled Radau on the stiff spring (atol/rtol = 1e-3, the spec's ratio): from
    rtol 1e-9 to 1e-10 the steps grew 3.3x (1208 -> 3996, Jacobians 73 -> 931): its Newton
    increments stall at the rounding noise of f (eps K |x| for K = 1e6) above newton_tol,
    which was taken for divergence and halved h. Measured now: 1174 -> 2183 steps. Each
    run stays accurate against the independent reference."""
    steps, errors = {}, {}
    for rtol in (1e-9, 1e-10):
        s, t, q, _ = _run("stiff_spring", backend="compiled", method="Radau", rtol=rtol,
                          atol=rtol * 1e-3)
        assert s.traj.status == "ok", s.traj.message
        steps[rtol] = s.traj.n_steps
        errors[rtol] = np.abs(q - ref_stiff_spring(t)).max()
    assert steps[1e-10] <= 3 * steps[1e-9], steps
    # the global error follows the tolerance (measured 6.1e-10 and 4.0e-11)
    assert errors[1e-9] < 1e-8 and errors[1e-10] < 1e-9, errors
    assert errors[1e-10] < errors[1e-9]
