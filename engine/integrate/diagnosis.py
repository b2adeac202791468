"""Why a run stopped where it did: the state where it stopped, singular or near it.

A run that used up its budget or its step size approaching a singular state (A -> 0 as a
circle collapses) then says why, not only that the budget ran out.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.formulations import Formulation
from cdyn.engine.integrate.trajectory import CauseKind, FailureCause, Trajectory
from cdyn.engine.numeric.dynamics import DynamicsError, RankLossError, SingularMassError

#: A failure is said to be near a rank loss when sigma_r0/sigma_1 at its last state is
#: below this (the run stopped, on its step or time budget or a step-size collapse, before
#: the margin reached RANK_LOSS_RCOND: a circle shrinking to a point at t = 1 stopped Radau
#: at t = 0.987, margin 0.013). Only the message changes, not the outcome.
RANK_WATCH = 5e-2


def state_diagnosis(formulation: Formulation, t: float, q, q_dot) -> FailureCause | None:
    """The cause when the state (t, q, q_dot) is singular or near it, else None: M
    singular, A rank-deficient, or A near a rank loss (sigma_r0/sigma_1 < RANK_WATCH)."""
    dynamics = formulation.dynamics
    try:
        margin = dynamics.rank_margin(t, np.asarray(q), np.asarray(q_dot))
        dynamics.acceleration(t, np.asarray(q), np.asarray(q_dot))
    except RankLossError as exc:
        return FailureCause(CauseKind.RANK_LOSS, t, str(exc))
    except SingularMassError as exc:
        return FailureCause(CauseKind.SINGULAR_MASS, t, str(exc))
    except (DynamicsError, ValueError, FloatingPointError, np.linalg.LinAlgError):
        return None
    if margin < RANK_WATCH:
        cal = dynamics.calibration
        return FailureCause(
            CauseKind.NEAR_RANK_LOSS, t,
            f"the constraint Jacobian A is near a rank loss at t={t:.17g} "
            f"(sigma_{cal.rank}/sigma_1 = {margin:.3g} of its start value; the constraint "
            "force needed grows without bound as it falls to 0)")
    return None


def near_singularity(formulation: Formulation, traj: Trajectory, t: float, y) -> None:
    """Append :func:`state_diagnosis` at the last accepted state (t, y) to a failure."""
    try:
        q, q_dot = formulation.state(t, y)
    except (DynamicsError, ValueError, FloatingPointError, np.linalg.LinAlgError):
        return
    found = state_diagnosis(formulation, t, q, q_dot)
    if found:
        traj.add_diagnosis(found, found.message)
