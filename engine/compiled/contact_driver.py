"""Unilateral rows on the compiled backend: C integrates each smooth phase, Python each
transition.

The semantics are the Python driver's (:mod:`cdyn.engine.integrate.contact`); only the
smooth motion between two transitions runs elsewhere. Each phase is one
:class:`~cdyn.engine.compiled.driver.CompiledDriver` call on the library of the phase's
active set (:mod:`.contact_codegen`: the active rows held as holonomic rows of Eq. (5),
and one stop event per row after the spec's: a free row's gap, an active row's contact
force, both falling). C locates the earliest crossing on its own dense output, as it
locates the spec's events (csrc/uk_events.c), and ends the phase there; the transition
(the impact law, the active set by the complementarity problem, the Zeno extrapolation)
is :class:`~cdyn.engine.integrate.contact.Contacts`' own, and C restarts from the state
after it with the last step size (at most the predicted flight's first fraction, as the
Python driver). A Zeno sequence's contact, dated at its accumulation time, ends a phase
there so that its event has the state of that time.

The phases' samples, events and counters are joined into one Trajectory, with the
active sets (``contact_changes``) and impacts the post-processing reads.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from cdyn.engine.compiled.driver import CompiledDriver, constraint_solve_text
from cdyn.engine.integrate.contact import Transition, contacts_of
from cdyn.engine.integrate.driver import endings_reported
from cdyn.engine.integrate.events import EventFunctions, EventRecord
from cdyn.engine.integrate.trajectory import Trajectory, WorkLimit
from cdyn.engine.spec.event_kinds import CONTACT, FALLING, IMPACT, RELEASE, STOP

#: The phases' name of row K's transition function ("<prefix>K"): no spec event's name
#: (a YAML word) starts with a NUL, so a phase's stop is told from a spec's stop event.
TRANSITION_PREFIX = "\0unilateral "


class ContactRun:
    """One integration with unilateral rows on the compiled backend (see the module).

    Parameters
    ----------
    library_for : callable
        ``library_for(active) -> CompiledLibrary``: the library of an active set (bool
        tuple, length k).
    formulation, method, t0, y0, t1, sample_times
        As :class:`CompiledDriver`'s.
    events : EventFunctions
        The spec's events and (``unilateral``) rows.
    options
        rtol, atol, max_steps, max_wall_time, alpha, beta, progress: as
        :class:`CompiledDriver`'s.
    """

    def __init__(self, library_for: Callable, formulation, method: str, t0: float,
                 y0: np.ndarray, t1: float, sample_times: np.ndarray, *,
                 events: EventFunctions, rtol: float, atol, max_steps: int,
                 max_wall_time: float, alpha: float = 1.0, beta: float = 1.0,
                 progress: Callable | None = None):
        self.library_for, self.formulation, self.method = library_for, formulation, method
        self.t0, self.y0, self.t1 = float(t0), np.asarray(y0, dtype=float), float(t1)
        self.times = np.asarray(sample_times, dtype=float)
        self.events, self.rows = events, events.unilateral
        self.rtol, self.atol = rtol, atol
        self.max_steps, self.max_wall_time = max_steps, max_wall_time
        self.alpha, self.beta, self.progress = alpha, beta, progress
        self.contacts = contacts_of(formulation, self.rows, rtol, float(np.min(atol)))
        #: 1 when the state ends with the work W of the energy balance
        self.nw = formulation.nw
        k, spec_names = len(self.rows.names), tuple(events.names)
        self.n_spec = len(spec_names)
        # the transition functions' names cannot clash with the spec's events
        self.phase_events = EventFunctions(
            spec_names + tuple(f"{TRANSITION_PREFIX}{i}" for i in range(k)),
            tuple(events.directions) + (FALLING,) * k,
            tuple(events.actions) + (STOP,) * k, events.values)

    def run(self) -> Trajectory:
        """Integrate (every ending is reported in the Trajectory, as the drivers': a
        failure, a budget or a signal inside a transition too)."""
        traj = Trajectory()
        self.q_rows, self.qd_rows, self.work = [], [], []
        self.t = self.t0
        with endings_reported(traj, self):
            self._loop(traj)
        n = self.formulation.dynamics.n
        traj.t_last = float(self.t)
        traj.q = np.array(self.q_rows, dtype=float).reshape(-1, n)
        traj.q_dot = np.array(self.qd_rows, dtype=float).reshape(-1, n)
        traj.work = np.array(self.work, dtype=float) if self.work else []
        return traj

    def _loop(self, traj: Trajectory) -> None:
        """The phases and transitions from t0 to t1 (see the module)."""
        started = time.perf_counter()
        contacts, form, times = self.contacts, self.formulation, self.times
        t, y = self.t0, self.y0
        # the samples at t0 are the given state's (before an impact at the start), as
        # the Python driver records them
        q0, q_dot0 = form.state(t, y)
        for _ in range(int(np.count_nonzero(times <= t))):
            self.q_rows.append(np.array(q0, dtype=float))
            self.qd_rows.append(np.array(q_dot0, dtype=float))
            traj.t.append(t)
            if self.nw:
                self.work.append(float(form.work(y) or 0.0))
        y, found = contacts.start(t, y)
        traj.events.extend(found)
        traj.contact_changes.append((t, tuple(bool(a) for a in contacts.active)))
        h_next = 0.0
        self.solves = [0, 0, 0]
        while True:
            t_end = min([self.t1] + [t_c for t_c, _ in contacts.pending if t_c > t])
            seg_times = times[(times > t) & (times <= t_end)]
            driver = CompiledDriver(
                self.library_for(tuple(bool(a) for a in contacts.active)), form,
                self.method, t, y, t_end, seg_times, rtol=self.rtol, atol=self.atol,
                max_steps=self.max_steps - traj.n_steps,
                max_wall_time=self.max_wall_time - (time.perf_counter() - started),
                alpha=self.alpha, beta=self.beta, progress=self.progress,
                events=self.phase_events)
            driver.run_state.h_abs = h_next  # as the Python driver's restart: the last h
            seg = driver.run()
            self._join(traj, seg)
            run = driver.run_state  # the solves of A M^-1 A^T by path, over the phases
            self.solves = [a + int(b) for a, b in zip(self.solves, (
                run.n_envelope_solves, run.n_dense_solves, run.n_svd_solves), strict=True)]
            traj.constraint_solve = constraint_solve_text(*self.solves)
            transition = None
            if seg.stopped_by is not None and \
                    seg.stopped_by.name.startswith(TRANSITION_PREFIX):
                record = traj.events.pop()  # a transition, not one of the spec's events
                i = int(record.name[len(TRANSITION_PREFIX):])
                transition = Transition(record.t, RELEASE if contacts.active[i] else IMPACT,
                                        i)
            self.t = t = float(driver.t)
            if seg.status != "ok" or (seg.stopped_by is not None and transition is None):
                self._ending(traj, seg)
                return
            y = driver.y[:driver.run_state.ny].copy()
            h_next = float(driver.run_state.h_abs)
            traj.events.extend(self._due(t, y))
            if transition is None and t >= self.t1:
                return
            if transition is not None:
                y = self._transition(traj, transition, t, y)
                if contacts.max_first_step is not None:
                    h_next = min(h_next, contacts.max_first_step)

    def _join(self, traj: Trajectory, seg: Trajectory) -> None:
        """One phase's samples, events and counters into the run's Trajectory."""
        traj.t.extend(seg.t)
        self.q_rows.extend(np.asarray(seg.q))
        self.qd_rows.extend(np.asarray(seg.q_dot))
        self.work.extend(list(seg.work))
        traj.events.extend(seg.events)
        traj.n_steps += seg.n_steps
        traj.n_restarts += seg.n_restarts
        traj.nfev, traj.njev, traj.nlu = (traj.nfev + seg.nfev, traj.njev + seg.njev,
                                          traj.nlu + seg.nlu)
        traj.stepping_s += seg.stepping_s
        traj.steps = list(traj.steps) + list(seg.steps)
        traj.jacobian = seg.jacobian
        traj.last_state = seg.last_state

    def _ending(self, traj: Trajectory, seg: Trajectory) -> None:
        """A phase that ended the run (a failure, a budget, a signal, a stop event)."""
        traj.status, traj.message, traj.cause = seg.status, seg.message, seg.cause
        traj.limit, traj.interrupt_exit_code = seg.limit, seg.interrupt_exit_code
        traj.stopped_by = seg.stopped_by
        if seg.limit == WorkLimit.MAX_STEPS:  # the phase's budget was what was left
            traj.message = (f"stopped at t={seg.t_last:.17g}: reached simulate.max_steps "
                            f"= {self.max_steps}")
        elif seg.limit == WorkLimit.MAX_WALL_TIME:
            traj.message = (f"stopped at t={seg.t_last:.17g}: exceeded "
                            f"simulate.max_wall_time = {self.max_wall_time:g} s")

    def _due(self, t: float, y: np.ndarray) -> list[EventRecord]:
        """The Zeno contacts dated at t (a phase ended there for them), at the state."""
        contacts, out, keep = self.contacts, [], []
        for t_c, i in contacts.pending:
            if t_c <= t:
                q, q_dot = self.formulation.state(t, y)
                out.append(EventRecord(float(t_c), self.rows.names[i], CONTACT,
                                       np.array(q, dtype=float), np.array(q_dot, dtype=float)))
            else:
                keep.append((t_c, i))
        contacts.pending = keep
        return out

    def _transition(self, traj: Trajectory, transition: Transition, t: float,
                    y: np.ndarray) -> np.ndarray:
        """Apply an impact or release at t (y: the state before it): the state after."""
        contacts = self.contacts
        contacts.last_impact = None
        y, found = contacts.apply(transition, t, y)
        traj.events.extend(found)
        if contacts.last_impact is not None:
            traj.impacts.append((float(t), contacts.last_impact["delta_T"],
                                 contacts.last_impact["lam"]))
        traj.contact_changes.append((float(t), tuple(bool(a) for a in contacts.active)))
        traj.n_restarts += 1
        return y
