"""The integration drivers' common ending, and the Python driver over scipy's solvers.

solve_ivp is not used because cdyn must (i) check every accepted state for NaN/Inf itself
(LSODA reports success with NaNs), (ii) bound the work (steps and wall time; solve_ivp has
no max-steps option and LSODA never stops on a finite-time blow-up), (iii) let a
formulation correct the state after a step (projection) or restart it (re-partition), and
(iv) stop promptly and cleanly on SIGINT/SIGTERM with the partial result, and (v) find the
spec's events in each accepted step (:mod:`cdyn.engine.integrate.events`) with the
formulation's own view of the state.
Output values come from each step's dense output, never from interpolating stored steps.

:class:`Driver` is the base of both drivers (this one and the C one,
:class:`cdyn.engine.compiled.driver.CompiledDriver`): it owns the one way a run ends --
a numerical failure, a used-up budget or a signal becomes the Trajectory's status and
message with the time reached, never an exception.
"""

from __future__ import annotations

import contextlib
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from cdyn.engine.contract.methods import METHODS as METHOD_RECORDS
from cdyn.engine.contract.methods import Restart
from cdyn.engine.formulations import Formulation
from cdyn.engine.integrate.diagnosis import near_singularity
from cdyn.engine.integrate.events import EventFunctions, EventLocator, stops
from cdyn.engine.integrate.methods import IMPLICIT, fd_jacobian, solver_class
from cdyn.engine.integrate.trajectory import CauseKind, FailureCause, Trajectory, WorkLimit
from cdyn.engine.interrupts import Interrupted, as_interrupted, clear_pending
from cdyn.engine.numeric.dynamics import DynamicsError, RankLossError, SingularMassError

#: Numerical trouble inside a solver's own code: scipy raises ValueError for NaN/Inf inside
#: its linear algebra (Radau, BDF).
NUMERIC_ERRORS = (FloatingPointError, ZeroDivisionError, OverflowError, ValueError,
                  np.linalg.LinAlgError)
#: The rank of A is checked at every accepted state (an SVD of the m x n matrix) up to
#: this size m*n, and at every RANK_MONITOR_STRIDE-th one above it (a 200 x 400 SVD costs
#: ~10 ms, more than a step of the right-hand side).
RANK_MONITOR_FULL_SIZE = 4096
RANK_MONITOR_STRIDE = 10


def dynamics_cause(exc: DynamicsError, t: float) -> FailureCause | None:
    """The cause a DynamicsError names (None when it names none: e.g. a NaN)."""
    if isinstance(exc, RankLossError):
        return FailureCause(CauseKind.RANK_LOSS, t, str(exc))
    if isinstance(exc, SingularMassError):
        return FailureCause(CauseKind.SINGULAR_MASS, t, str(exc))
    return None


@contextlib.contextmanager
def endings_reported(traj: Trajectory, driver):
    """Every ending of the integration inside the block reported in ``traj`` at the time
    ``driver.t`` reached: a failure of the dynamics (with its cause), a numerical error
    of ``driver.method``, or a signal (the partial result is the answer; the signal is
    handled). The one ending rule of the Python driver and of the compiled contact run."""
    try:
        yield
    except DynamicsError as exc:
        traj.fail(f"stopped at t={driver.t:.17g}: {exc}", dynamics_cause(exc, driver.t))
    except NUMERIC_ERRORS as exc:
        traj.fail(f"stopped at t={driver.t:.17g}: {driver.method}: {exc}")
    except (KeyboardInterrupt, Interrupted) as exc:
        signal = as_interrupted(exc)
        clear_pending()  # handled: the partial result is the answer
        traj.status = "interrupted"
        traj.message = f"interrupted by {signal.signal_name} at t={driver.t:.17g}"
        traj.interrupt_exit_code = signal.exit_code


class Driver(ABC):
    """One integration from (t0, y0) to t1, sampled at ``sample_times``.

    Subclasses implement :meth:`_integrate` (the step loop; it raises on numerical
    trouble and signals, and sets :attr:`t` to the time reached), :meth:`_release`
    (always called) and :meth:`_finish` (counters, samples; after the loop ended however
    it ended). :meth:`run` owns the ending.

    Parameters
    ----------
    method : str
    t0, t1 : float
    sample_times : ndarray (N,)
        Ascending output times.
    max_steps, max_wall_time : int, float
        The budgets (`simulate.max_steps`, `simulate.max_wall_time`).
    progress : callable, optional
        Called with the current t now and then.
    """

    def __init__(self, method: str, t0: float, t1: float, sample_times: np.ndarray, *,
                 max_steps: int, max_wall_time: float,
                 progress: Callable[[float], None] | None = None):
        self.traj = Trajectory()
        self.method = method
        self.t0, self.t1, self.t = t0, t1, t0
        self.sample_times = sample_times
        self.max_steps, self.max_wall_time = max_steps, max_wall_time
        self.progress = progress
        self.started = time.perf_counter()

    def run(self) -> Trajectory:
        """Integrate; every ending is reported in the Trajectory (see the module)."""
        traj = self.traj
        try:
            with endings_reported(traj, self):
                self._integrate()
        finally:
            self._release()
        self._finish()
        traj.t_last = float(self.t)
        if traj.status == "ok" and traj.stopped_by is None and \
                self._samples_taken() < len(self.sample_times):
            traj.fail(f"integration ended at t={self.t:.17g} before the last output time")
        return traj

    def out_of_budget(self, n_steps: int) -> bool:
        """Fail the run (True) when ``n_steps`` or the wall time used up a budget."""
        if n_steps >= self.max_steps:
            self.traj.fail(f"stopped at t={self.t:.17g}: reached simulate.max_steps = "
                           f"{self.max_steps}")
            self.traj.limit = WorkLimit.MAX_STEPS
            return True
        if time.perf_counter() - self.started > self.max_wall_time:
            self.traj.fail(f"stopped at t={self.t:.17g}: exceeded simulate.max_wall_time = "
                           f"{self.max_wall_time:g} s")
            self.traj.limit = WorkLimit.MAX_WALL_TIME
            return True
        return False

    @abstractmethod
    def _integrate(self) -> None:
        """The step loop."""

    @abstractmethod
    def _release(self) -> None:
        """Free what the loop holds (called however it ended)."""

    @abstractmethod
    def _finish(self) -> None:
        """Counters and samples into the Trajectory (after the loop)."""

    @abstractmethod
    def _samples_taken(self) -> int:
        """How many of the sample times were reached."""


class PythonDriver(Driver):
    """The step loop over a scipy OdeSolver (see the module docstring).

    ``sink(t, q, q_dot, work)``, when given, receives each sample instead of the
    Trajectory's lists (cdyn.engine.run streams large outputs to disk through it); ``work``
    is W of the energy balance, or None without one.

    ``events``, when given, are located in every accepted step (into the Trajectory's
    ``events``); a stop event ends the run at its time, with the samples up to it.
    """

    def __init__(self, formulation: Formulation, method: str, t0: float, y0: np.ndarray,
                 t1: float, sample_times: np.ndarray, *, rtol: float, atol: float,
                 max_steps: int, max_wall_time: float,
                 progress: Callable[[float], None] | None = None,
                 sink: Callable[..., None] | None = None,
                 events: EventFunctions | None = None):
        super().__init__(method, t0, t1, np.asarray(sample_times, dtype=float),
                         max_steps=max_steps, max_wall_time=max_wall_time, progress=progress)
        self.formulation = formulation
        self.solver_cls = solver_class(method)
        # How a corrected state re-enters the solver: the record's restart kind names it
        # (the solver class's reset_state hook, or a new solver object).
        self._reenter = {Restart.RESYNC: self._resync,
                         Restart.RESYNC_DIFFERENCES: self._resync,
                         Restart.NEW_SOLVER: self._restart}[METHOD_RECORDS[method].restart]
        self.rtol, self.atol = rtol, atol
        self.sink = sink
        self.locator = EventLocator(events, formulation.state) if events is not None \
            else None
        # the unilateral rows (impacts, contact, release): cdyn.engine.integrate.contact
        self.contacts = None
        if events is not None and events.unilateral is not None:
            from cdyn.engine.integrate.contact import contacts_of

            # a checkpointed run's next segment goes on with the rows' state (active set,
            # impact history, pending Zeno contacts) of the one before, or of the
            # checkpoint it resumed from
            self.contacts = contacts_of(formulation, events.unilateral, rtol,
                                        float(np.min(atol)))
        self.y = np.array(y0, dtype=float)
        self.next_sample = 0
        self.solver = None
        self.started_loop = False  # past the start checks (a failure may be diagnosed)
        self.fallbacks = 0  # Jacobian evaluations that fell back to finite differences
        self.steps: list[tuple[float, float]] = []  # (t, h) of accepted steps
        # active unilateral rows change A and b: the term derivatives do not cover them
        self.jac = self._analytic_jacobian() if method in IMPLICIT and \
            formulation.has_jacobian and self.contacts is None else None
        self.traj.jacobian = "analytic" if self.jac is not None else (
            "finite differences" if method in IMPLICIT else "not used")
        self.traj.newton_solve = "dense LU" if method in IMPLICIT else "not used"

    def _analytic_jacobian(self) -> Callable:
        formulation = self.formulation

        def jac(t, y):
            J = formulation.jacobian(t, y)
            if J is None or not np.all(np.isfinite(J)):
                # Not finite at this state (e.g. 0/0 where K is singular): finite
                # differences of the right-hand side instead.
                self.fallbacks += 1
                J = fd_jacobian(formulation.rhs, t, y)
            return J

        return jac

    def _record(self, t, y) -> None:
        q, q_dot = self.formulation.state(t, y)
        work = self.formulation.work(y)
        if self.sink is not None:
            self.sink(float(t), q, q_dot, work)
            return
        traj = self.traj
        traj.t.append(float(t))
        traj.q.append(np.array(q, dtype=float))
        traj.q_dot.append(np.array(q_dot, dtype=float))
        if work is not None:
            traj.work.append(work)
        sensitivities = self.formulation.sensitivities(y)
        if sensitivities is not None:
            traj.sensitivities.append(sensitivities)

    def _make_solver(self, t, y, first_step=None):
        kwargs = {"rtol": self.rtol, "atol": self.atol}
        if self.jac is not None:
            kwargs["jac"] = self.jac
        if first_step is not None and first_step > 0:
            kwargs["first_step"] = min(first_step, self.t1 - t)
        return self.solver_cls(self.formulation.rhs, t, y, self.t1, **kwargs)

    def _integrate(self) -> None:
        formulation, traj, times = self.formulation, self.traj, self.sample_times
        t0, t1, y = self.t0, self.t1, self.y
        if not np.all(np.isfinite(y)):
            raise DynamicsError("initial state is not finite")
        while self.next_sample < len(times) and times[self.next_sample] <= t0:
            self._record(t0, y)
            self.next_sample += 1
        dynamics = formulation.dynamics
        calibration = dynamics.calibration
        self.started_loop = True
        if calibration is not None and calibration.kind == "singular":
            raise DynamicsError(calibration.note)
        monitor_rank = calibration is not None and calibration.kind in ("full", "redundant")
        stride = 1 if dynamics.m * dynamics.n <= RANK_MONITOR_FULL_SIZE else \
            RANK_MONITOR_STRIDE
        contacts = self.contacts
        if contacts is not None:  # the active set at the start (an impact at t0 first)
            self.y = y = self._start_contacts(t0, y)
        self.solver = solver = self._timed(self._make_solver, t0, y)
        locator = self.locator
        if locator is not None:
            locator.reset(t0, y)
        t = t0
        while t < t1:
            if self.out_of_budget(traj.n_steps):
                break
            message = self._timed(solver.step)
            if solver.status == "failed":
                traj.fail(f"{self.method} failed at t={solver.t:.17g}: {message}")
                break
            traj.n_steps += 1
            t_new, y_new = solver.t, solver.y
            self.steps.append((t_new, t_new - t))
            if not np.all(np.isfinite(y_new)):
                bad = np.flatnonzero(~np.isfinite(y_new))
                traj.fail(f"state became non-finite (NaN/Inf) in a step from t={t:.17g} to "
                          f"t={t_new:.17g} (state entries {bad.tolist()})")
                break
            if contacts is not None:  # the active set changes the calibration
                monitor_rank = dynamics.calibration.kind in ("full", "redundant")
            if monitor_rank and traj.n_steps % stride == 0:
                # Raises DynamicsError on a rank loss, before the samples past it are kept.
                traj.min_rank_margin = min(traj.min_rank_margin, dynamics.rank_margin(
                    t_new, *formulation.state(t_new, y_new)))
            # only for a sample inside the step or events (DOP853's costs 3 evaluations)
            dense = _StepInterpolant(solver, self._timed)
            stop = None
            transition = contacts.find(t_new, y_new, dense) if contacts is not None \
                else None
            if locator is not None:
                # The step's end before any correction decides the sign the next step
                # starts from: a projection that moves g across zero then neither repeats
                # nor hides the crossing (it is found in one of the two steps).
                found = locator.step(t_new, y_new, dense)
                if contacts is not None:  # past an impact or release: another motion
                    found = sorted([r for r in found if transition is None or
                                    r.t <= transition.t] + contacts.due(
                        t_new, dense, None if transition is None else transition.t),
                        key=lambda r: r.t)
                first_stop = stops(found)
                if first_stop is not None:  # the run ends there: later events never happen
                    found, stop = found[:first_stop + 1], found[first_stop]
                    transition = None
                traj.events.extend(found)
            last = t_new if stop is None else stop.t
            if transition is not None:
                last = transition.t
            while self.next_sample < len(times) and times[self.next_sample] <= last:
                ts = times[self.next_sample]
                self._record(ts, y_new if ts == t_new else self._timed(dense(), ts))
                self.next_sample += 1
            if stop is not None:
                self.t, self.y = stop.t, y_new if stop.t == t_new else dense()(stop.t)
                traj.stop(stop)
                break
            if transition is not None:
                self.t = t = transition.t
                self.y = y = self._transition(transition, t, y_new if t == t_new else
                                              dense()(t))
                solver = self.solver
                if locator is not None:
                    locator.reset(t, y)
                continue
            self.t, self.y = t, y = t_new, y_new
            corrected = self._timed(formulation.after_step, t, y) \
                if formulation.modifies_state else None
            if contacts is not None and formulation.modifies_state and \
                    contacts.active.any() and t < t1:
                corrected = contacts.project(t, y if corrected is None else corrected)
            if corrected is not None and t < t1:
                self.y = y = corrected
                solver = self._timed(self._reenter, solver, t, y)
            elif self._timed(formulation.needs_restart, t, y) and t < t1:
                q, q_dot = formulation.state(t, y)
                self.y = y = self._timed(formulation.restart, t, q, q_dot,
                                         formulation.work(y) or 0.0)
                solver = self._timed(self._restart, solver, t, y)
            if self.progress is not None:
                self.progress(t)

    def _start_contacts(self, t0, y0):
        """The unilateral rows' active set at the start (an impact at t0 where a row at
        g = 0 approaches): the state the integration starts from."""
        y, found = self._timed(self.contacts.start, t0, y0)
        self.traj.events.extend(found)
        self.traj.contact_changes.append((float(t0), tuple(bool(a) for a in
                                                           self.contacts.active)))
        return y

    def _transition(self, transition, t, y):
        """Apply an impact or release at t (y: the state before it): its events are
        kept, the integrator restarts from the state after it."""
        contacts, traj = self.contacts, self.traj
        contacts.last_impact = None
        y, found = self._timed(contacts.apply, transition, t, y)
        traj.events.extend(found)
        if contacts.last_impact is not None:
            traj.impacts.append((float(t), contacts.last_impact["delta_T"],
                                 contacts.last_impact["lam"]))
        traj.contact_changes.append((float(t), tuple(bool(a) for a in contacts.active)))
        self._count(self.solver)
        step = self.solver.step_size
        if contacts.max_first_step is not None:
            step = min(step, contacts.max_first_step)
        self.solver = self._timed(self._make_solver, t, y, step)
        traj.n_restarts += 1
        contacts.reset(t, y)
        return y

    def _timed(self, fn, *args):
        """``fn(*args)``, its time added to the Trajectory's ``stepping_s``: the method's
        own work (steps, first step size, dense output, the formulation's corrections and
        restarts), not the rank monitor, the samples' storage or the progress display."""
        tick = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.traj.stepping_s += time.perf_counter() - tick

    def _resync(self, solver, t, y):
        """The solver with its state corrected to ``y`` after a step (projection), by its
        class's hook (cdyn.engine.integrate.solvers): its step size, order and history
        kept."""
        solver.reset_state(t, y, self.formulation.rhs)
        return solver

    def _restart(self, solver, t, y):
        """A new solver at (t, y) with the last step size (its counters kept)."""
        self._count(solver)
        self.solver = solver = self._make_solver(t, y, solver.step_size)
        self.traj.n_restarts += 1
        return solver

    def _count(self, solver) -> None:
        traj = self.traj
        traj.nfev += int(getattr(solver, "nfev", 0))
        traj.njev += int(getattr(solver, "njev", 0))
        traj.nlu += int(getattr(solver, "nlu", 0))

    def _release(self) -> None:
        pass  # scipy's solvers hold nothing to free

    def _finish(self) -> None:
        traj = self.traj
        if self.solver is not None:
            self._count(self.solver)
        if traj.status == "failed" and traj.cause is None and self.started_loop:
            near_singularity(self.formulation, traj, self.t, self.y)
        if self.fallbacks:
            traj.jacobian = f"analytic ({self.fallbacks} evaluations by finite differences)"
        traj.steps = self.steps

    def _samples_taken(self) -> int:
        return self.next_sample


class _StepInterpolant:
    """The dense output of the solver's last step, made on first use (timed as the
    method's work)."""

    def __init__(self, solver, timed: Callable):
        self.solver, self.timed, self.fn = solver, timed, None

    def __call__(self) -> Callable:
        if self.fn is None:
            self.fn = self.timed(self.solver.dense_output)
        return self.fn


def integrate_python(formulation: Formulation, method: str, t0: float, y0: np.ndarray,
                     t1: float, sample_times: np.ndarray, *, rtol: float, atol: float,
                     max_steps: int, max_wall_time: float,
                     progress: Callable[[float], None] | None = None,
                     sink: Callable[..., None] | None = None,
                     events: EventFunctions | None = None) -> Trajectory:
    """Integrate from (t0, y0) to t1 with scipy's ``method`` and sample at
    ``sample_times`` (see :class:`PythonDriver`).

    Never raises for numerical trouble: a failure is reported in the Trajectory's status
    and message (where and why), with the samples computed before it.
    """
    return PythonDriver(formulation, method, t0, y0, t1, sample_times, rtol=rtol, atol=atol,
                        max_steps=max_steps, max_wall_time=max_wall_time, progress=progress,
                        sink=sink, events=events).run()
