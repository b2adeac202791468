"""The vocabulary of the spec's `events` section, and one event as validated.

Standard library only: the run layer reads an event's direction and action (a warm
``cdyn run`` imports no sympy, so it may not import the section reader,
:mod:`cdyn.engine.spec.events_section`, which reads expressions).
"""

from __future__ import annotations

from dataclasses import dataclass

#: `direction`: which zero crossings of `when` are events. Rising: from negative to
#: positive (``when`` < 0 at the step's start, >= 0 at its end); falling: the reverse.
RISING, FALLING, BOTH = "rising", "falling", "both"
DIRECTIONS = (RISING, FALLING, BOTH)
#: `action`: what an event does. Record: its time, name and state are kept and the run
#: goes on; stop: the same, and the run ends there (status "ok").
RECORD, STOP = "record", "stop"
ACTIONS = (RECORD, STOP)
#: What a unilateral row's transition is (`constraints.unilateral`): an impact (g reaches
#: 0 with g_dot < 0), a contact (the row becomes active), a release (it leaves contact).
IMPACT, CONTACT, RELEASE = "impact", "contact", "release"
#: Every kind of a row of the events group (the summary's ``by_kind`` keys).
EVENT_KINDS = (IMPACT, CONTACT, RELEASE, RECORD, STOP)
#: The keys of one event.
EVENT_KEYS = ("name", "when", "direction", "action")


@dataclass(frozen=True)
class EventSpec:
    """One entry of `events`, validated.

    Attributes
    ----------
    name : str
        As given, or ``events[K]`` (its position) when the entry gives none.
    when : sympy.Expr
        The event function g(q, q_dot, t, parameters); an event is a zero crossing.
    text : str
        ``when`` as written (for messages).
    direction : {"rising", "falling", "both"}
    action : {"record", "stop"}
    line : int or None
        The entry's YAML line.
    """

    name: str
    when: object
    text: str
    direction: str = BOTH
    action: str = RECORD
    line: int | None = None
