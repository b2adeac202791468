"""How a C driver or evaluation of the compiled backend ends, one :class:`Outcome` each.

In the spirit of diffrax's ``RESULTS``: every status a C function can return is a record
here (its name, its integer code, what it means and what the Python side does with it),
and both sides read the records: the generated header ``compiled/csrc/cdyn_abi.h``
declares them as the C enum ``ST_<NAME>`` (:mod:`.abi`), ``compiled/constants.py`` takes
its ``ST_*`` from :data:`OUTCOME_CODES`. Adding a run outcome is one record here (see
docs/architecture.md, "How to add an event kind / a run outcome").

Standard library only: the header generator reads this file.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Handling(StrEnum):
    """What the Python driver (compiled/driver.py) does with a status."""

    #: The run reached t1: the trajectory ends with status ``success``.
    FINISH = "finish"
    #: A chunk, the step budget or the sample window ended the call: call again.
    RESUME = "resume"
    #: C hands the decision back (constraint-velocity's dependent set degraded).
    HAND_BACK = "hand-back"
    #: The run stopped: the trajectory fails with the message the driver composes.
    FAIL = "fail"
    #: An event ended the call at its located time (run->t, the state in y): the
    #: trajectory ends there with status ok (a `stop` event; the last event recorded).
    STOP = "stop"


@dataclass(frozen=True)
class Outcome:
    """One status of the C drivers and evaluations.

    Attributes
    ----------
    name : str
        Upper-case name; the C constant is ``ST_<name>``, the Python one
        ``compiled.constants.ST_<name>``.
    code : int
        The value C returns (fixed: a status never changes meaning; 0 is also every
        evaluation's "no error").
    handling : Handling
        What the Python driver does with it.
    meaning : str
        One line: when C returns it (the header's comment).
    """

    name: str
    code: int
    handling: Handling
    meaning: str


#: Every status, in code order (the codes are those of the drivers since the first
#: compiled backend; a new status takes the next free code).
OUTCOMES: tuple[Outcome, ...] = (
    Outcome("DONE", 0, Handling.FINISH, "t reached t1"),
    Outcome("PAUSE", 1, Handling.RESUME,
            "chunk, max_steps or half-full sample window: the caller decides"),
    Outcome("TOO_SMALL", 2, Handling.FAIL,
            "step size below the spacing of numbers (scipy's failure)"),
    Outcome("STATE_NONFINITE", 3, Handling.FAIL, "an accepted step's state is not finite"),
    Outcome("ACC_NONFINITE", 4, Handling.FAIL,
            "the acceleration (or the work rate) is not finite at an evaluation"),
    Outcome("M_NONFINITE", 5, Handling.FAIL, "the mass matrix is not finite"),
    Outcome("M_NOT_PD", 6, Handling.FAIL, "the mass matrix is not positive definite"),
    Outcome("NO_MEMORY", 7, Handling.FAIL, "an allocation failed"),
    Outcome("DEP_NONFINITE", 8, Handling.FAIL,
            "constraint-velocity: the dependent velocities are not finite"),
    Outcome("RESTART", 9, Handling.HAND_BACK,
            "constraint-velocity: re-choose the dependent set (the caller)"),
    Outcome("M_SINGULAR", 10, Handling.FAIL,
            "the mass matrix is numerically singular (the pivot test of mass_check.py)"),
    Outcome("RANK_CHANGED", 11, Handling.FAIL,
            "dependent constraints: the rank of A left r0 (uk_rank.c)"),
    Outcome("EVENT_STOP", 12, Handling.STOP,
            "an event of action CDYN_EVENT_STOP: run->t is its located time, y the state "
            "there, the event the last entry of the event buffer (uk_events.c)"),
)
#: Name -> code.
OUTCOME_CODES: dict[str, int] = {o.name: o.code for o in OUTCOMES}
#: Code -> record.
OUTCOME_BY_CODE: dict[int, Outcome] = {o.code: o for o in OUTCOMES}


def outcome(code: int) -> Outcome:
    """The record of status ``code``.

    Raises
    ------
    KeyError
        No status has that code (a library of another layout; the load-time check of
        compiled/structs.py refuses those before any call).
    """
    return OUTCOME_BY_CODE[code]
