"""Events: zero crossings of the spec's ``when`` functions, located on the dense output.

The Python driver (:class:`cdyn.engine.integrate.driver.PythonDriver`) hands each
accepted step to an :class:`EventLocator`. The event functions are evaluated at the
step's two ends (exact states) and at :data:`PROBES_PER_STEP` points of the step's
interpolant in between, so that two crossings inside one step are both seen; each
sub-interval whose ends show a crossing in the event's direction is then narrowed by
Brent's method on the interpolant (scipy.optimize.brentq) to a few ulps of t: the time is
as accurate as the interpolant, i.e. the step's tolerance. A step is never shortened to
land on an event: the step sequence is that of a run without events.

A crossing is rising when g < 0 at the left end and g >= 0 at the right one, falling when
g > 0 then g <= 0: a zero exactly at a step's end belongs to that step, and a function
that starts at zero (a velocity released from rest) has no event at t_start.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cdyn.engine.spec.event_kinds import FALLING, RISING, STOP

#: Interior points of each step at which the interpolant is probed for crossings (a
#: function crossing zero twice between two probes is not seen: a step would have to
#: span most of an oscillation of g, far beyond what its error control allows).
PROBES_PER_STEP = 4
#: Brent's relative tolerance on t: scipy's smallest allowed value (4 ulps).
ROOT_RTOL = 4 * np.finfo(float).eps
#: Brent's absolute tolerance on t, as a fraction of the step: a few ulps of the step.
ROOT_XTOL_OF_STEP = 4 * np.finfo(float).eps


@dataclass(frozen=True)
class EventFunctions:
    """The events of a run as the driver evaluates them.

    Attributes
    ----------
    names, directions, actions : tuple of str, length k
        Per event (:mod:`cdyn.engine.spec.event_kinds`).
    values : callable
        ``values(t, q, q_dot) -> ndarray (k,)``: the k event functions at one state.
    unilateral : UnilateralRows or None
        The spec's unilateral rows (:mod:`cdyn.engine.integrate.contact`), which travel
        with the events to the Python driver.
    """

    names: tuple[str, ...]
    directions: tuple[str, ...]
    actions: tuple[str, ...]
    values: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    unilateral: object = None


@dataclass(frozen=True)
class EventRecord:
    """One event of a run.

    Attributes
    ----------
    t : float
    name : str
    kind : {"record", "stop"}
        The event's action.
    q, q_dot : ndarray (n,)
        The state at t (the interpolant's; on the step's end when the event is there).
    """

    t: float
    name: str
    kind: str
    q: np.ndarray
    q_dot: np.ndarray


def crosses(direction: str, left: float, right: float) -> bool:
    """Whether g going from ``left`` to ``right`` is a crossing in ``direction`` (see the
    module; NaN is never a crossing)."""
    rising = left < 0 <= right
    falling = left > 0 >= right
    if direction == RISING:
        return rising
    if direction == FALLING:
        return falling
    return rising or falling


class EventLocator:
    """Finds the events of each accepted step (see the module).

    Parameters
    ----------
    events : EventFunctions
    state : callable
        ``state(t, y) -> (q, q_dot)``: the formulation's view of a solver state.
    """

    def __init__(self, events: EventFunctions, state: Callable):
        self.events, self.state = events, state
        self.t_left = np.nan
        self.g_left = np.full(len(events.names), np.nan)

    def _g(self, t: float, y: np.ndarray) -> np.ndarray:
        q, q_dot = self.state(t, y)
        return np.asarray(self.events.values(t, q, q_dot), dtype=float).reshape(-1)

    def reset(self, t: float, y: np.ndarray) -> None:
        """The state the first step starts from."""
        self.t_left, self.g_left = float(t), self._g(t, y)

    def step(self, t_right: float, y_right: np.ndarray,
             dense: Callable[[], Callable]) -> list[EventRecord]:
        """The events of the step from the last state to (t_right, y_right), in time order
        (ties in the spec's order); the right end becomes the next step's left end.

        ``dense()`` gives the step's interpolant ``y(s)`` (called only when needed: it
        costs DOP853 three evaluations)."""
        t_left, g_left = self.t_left, self.g_left
        g_right = self._g(t_right, y_right)
        self.t_left, self.g_left = float(t_right), g_right
        interp = dense()
        inner = t_left + (t_right - t_left) * np.arange(1, PROBES_PER_STEP + 1) / (
            PROBES_PER_STEP + 1)
        times = np.concatenate(([t_left], inner, [t_right]))
        values = np.vstack([g_left, *(self._g(s, interp(s)) for s in inner), g_right])
        found: list[tuple[float, int]] = []
        for i, direction in enumerate(self.events.directions):
            for j in range(len(times) - 1):
                if crosses(direction, values[j, i], values[j + 1, i]):
                    found.append((self._root(i, interp, times[j], times[j + 1],
                                             values[j, i], values[j + 1, i]), i))
        found.sort()
        out = []
        for t_event, i in found:
            y_event = y_right if t_event == t_right else interp(t_event)
            q, q_dot = self.state(t_event, y_event)
            out.append(EventRecord(float(t_event), self.events.names[i],
                                   self.events.actions[i], np.array(q, dtype=float),
                                   np.array(q_dot, dtype=float)))
        return out

    def _root(self, i: int, interp: Callable, a: float, b: float, g_a: float,
              g_b: float) -> float:
        """The zero of event ``i`` in [a, b] on the interpolant (g_a, g_b: its values at
        the ends, which decided the crossing: the exact states' at the step's ends)."""
        from scipy.optimize import brentq

        if g_b == 0:
            return b

        def g(s: float) -> float:
            if s == a:
                return g_a
            if s == b:
                return g_b
            return float(self._g(s, interp(s))[i])

        return brentq(g, a, b, xtol=ROOT_XTOL_OF_STEP * (b - a) + np.finfo(float).tiny,
                      rtol=ROOT_RTOL)


def stops(records: list[EventRecord]) -> int | None:
    """The index of the first stop event of ``records`` (None: none)."""
    return next((k for k, r in enumerate(records) if r.kind == STOP), None)


def event_functions(spec, parameter_names: tuple[str, ...], p: np.ndarray,
                    start: tuple | None = None) -> EventFunctions | None:
    """The :class:`EventFunctions` of ``spec.events`` and ``spec.unilateral`` (None
    without either), lambdified over (t, q, q_dot) with the parameters bound to ``p``
    (the run's vector, in ``parameter_names`` order).

    ``start``: (t0, q0), the consistent initial state, where every unilateral gap must
    be >= 0 (:func:`cdyn.engine.integrate.unilateral_rows.refuse_penetrating_start`)."""
    unilateral = spec.unilateral
    if not spec.events and not unilateral:
        return None
    import scipy.optimize  # noqa: F401  (brentq's import now: setup time, not stepping)

    from cdyn.engine.integrate.unilateral_rows import (
        refuse_penetrating_start,
        unilateral_rows,
    )
    from cdyn.engine.numeric.lambdified import compile_numpy

    rows = unilateral_rows(spec, parameter_names, p)
    if rows is not None and start is not None:
        refuse_penetrating_start(spec, rows, *start)
    params = [spec.parameters[k] for k in parameter_names]
    fn = compile_numpy((spec.t, list(spec.q), list(spec.q_dot), params),
                       [e.when for e in spec.events])
    p = np.array(p, dtype=float)

    def values(t, q, q_dot):
        if not spec.events:
            return np.zeros(0)
        return np.array(fn(t, q, q_dot, p), dtype=float)

    return EventFunctions(tuple(e.name for e in spec.events),
                          tuple(e.direction for e in spec.events),
                          tuple(e.action for e in spec.events), values, rows)
