"""What an integration returns: the samples, how the run ended and why it failed.

:class:`Trajectory` is the one result type of both drivers (Python and C). Why a run
failed is a :class:`FailureCause` (a kind, the time and one sentence), never a string to
be searched: the replays that diagnose a compiled run, the rank audit and the checkpointed
runs decide by its ``kind``; the message a user reads is made from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class CauseKind(StrEnum):
    """Why a run failed, when a driver or a diagnosis knows it."""

    #: A lost rank (or a rise of the rank of dependent constraints).
    RANK_LOSS = "rank_loss"
    #: Stopped near a rank loss (sigma_r0/sigma_1 below the watch ratio).
    NEAR_RANK_LOSS = "near_rank_loss"
    #: M singular (or numerically so) at the state reached.
    SINGULAR_MASS = "singular_mass"


#: The causes a Python replay can name for a failed compiled run.
DIAGNOSED_CAUSES = frozenset(CauseKind)


@dataclass(frozen=True)
class FailureCause:
    """Why a run failed: a kind, where, and the sentence that says so.

    Attributes
    ----------
    kind : CauseKind
    t : float
        The time of the state diagnosed (nan when not known).
    message : str
        One sentence for the run's message.
    """

    kind: CauseKind
    t: float = math.nan
    message: str = ""


class WorkLimit(StrEnum):
    """The budget a run used up (``simulate.max_steps`` / ``simulate.max_wall_time``)."""

    MAX_STEPS = "max_steps"
    MAX_WALL_TIME = "max_wall_time"


@dataclass
class Trajectory:
    """Samples of a run and how it ended.

    Attributes
    ----------
    t : sequence of float, length N
    q, q_dot : sequences of ndarray (n,), or (N, n) arrays
        The samples (a streamed run keeps them on disk: see cdyn.engine.run.stream).
    work : sequence of float, length N (or empty)
        The work W of the energy balance at the samples (integrated as a state; empty
        when the model has no energy).
    status : {"ok", "failed", "interrupted"}
    message : str
    steps : sequence of (t, h)
        The accepted steps (the stiffness check reads them).
    events : list of EventRecord
        The spec's events found, in time order (:mod:`cdyn.engine.integrate.events`).
    """

    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    q_dot: list[np.ndarray] = field(default_factory=list)
    work: list[float] = field(default_factory=list)
    status: str = "ok"
    message: str = "integration reached t_end"
    t_last: float = math.nan
    n_steps: int = 0
    n_restarts: int = 0
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    #: The shell's exit code of the signal that interrupted the run (0: none).
    interrupt_exit_code: int = 0
    jacobian: str = "not used"
    #: How A M^-1 A^T was solved (the compiled driver counts each path; the Python
    #: backend's numeric dynamics factor it densely, by SVD where ill-conditioned).
    constraint_solve: str = "dense Cholesky (rank-revealing SVD where ill-conditioned)"
    #: How an implicit method solved its Newton systems: "dense LU", or the compiled
    #: Radau's "banded LU (lower ml, upper mu)" where the Jacobian is banded (uk_banded.c).
    newton_solve: str = "not used"
    steps: list = field(default_factory=list)
    #: Smallest sigma_r0(A)/scale seen at the accepted states (inf: not monitored).
    min_rank_margin: float = math.inf
    #: Why a failed run failed, when known.
    cause: FailureCause | None = None
    #: The budget a failed run used up, when that is how it stopped.
    limit: WorkLimit | None = None
    #: (q, q_dot) where the run stopped, when the driver keeps it (the compiled one).
    last_state: tuple | None = None
    #: Seconds the method itself worked: its steps, first step size and dense output
    #: (not the driver, sample storage or checks around it; see the drivers).
    stepping_s: float = 0.0
    events: list = field(default_factory=list)
    #: The stop event that ended the run (status "ok", before t_end), if one did.
    stopped_by: object = None
    #: Forward sensitivities at the samples, (k, 2n) each, when the run integrates them
    #: (cdyn.engine.formulations.sensitivity); empty otherwise.
    sensitivities: list = field(default_factory=list)
    #: The names of the sensitivities' targets (parameters, q0.X, q_dot0.X).
    sensitivity_names: tuple = ()
    #: (t, active) at the start and at each change of the unilateral rows' active set
    #: (active: tuple of bool, one per row); empty without unilateral rows.
    contact_changes: list = field(default_factory=list)
    #: (t, delta_T, lam) of each impact: the kinetic energy's jump (<= 0 for e <= 1) and
    #: the impulses of the rows at contact (k,), >= 0.
    impacts: list = field(default_factory=list)

    def fail(self, message: str, cause: FailureCause | None = None) -> None:
        """Mark the run failed with ``message`` (and ``cause`` when known)."""
        self.status, self.message = "failed", message
        if cause is not None:
            self.cause = cause

    def stop(self, event) -> None:
        """End the run at the stop event ``event`` (an EventRecord; status stays "ok")."""
        self.stopped_by = event
        self.message = f"stopped by event '{event.name}' at t={event.t:.17g}"

    def add_diagnosis(self, cause: FailureCause, text: str) -> None:
        """Append ``text`` (a diagnosis of ``cause``) to the message and keep the cause."""
        self.message = f"{self.message}; {text}"
        self.cause = cause


def output_times(t0: float, t1: float, samples: int | None, every: float | None,
                 times: tuple[float, ...] | None) -> np.ndarray:
    """The sample times of a run (always including t0; t1 where it falls on the grid)."""
    if times is not None:
        return np.asarray(times, dtype=float)
    if every is not None:
        count = int(math.floor((t1 - t0) / every + 1e-9)) + 1
        return t0 + every * np.arange(count)
    return np.linspace(t0, t1, samples or 1001)
