"""The compiled driver: DOP853, RK45 or Radau IIA in C, called chunk by chunk from Python.

It has the Python driver's contract (:class:`cdyn.engine.integrate.driver.Driver` owns the
ending of both): every accepted state is checked for NaN/Inf, ``max_steps`` is exact,
``max_wall_time`` and SIGINT/SIGTERM are honoured between chunks of steps (each chunk is
sized to take ~CHUNK_SECONDS), the samples come from each step's dense output and the same
:class:`~cdyn.engine.integrate.trajectory.Trajectory` is returned with the same failure
messages. No Python runs per step: C pauses only at the end of a chunk, when the stream
window is half full, or when constraint-velocity's dependent set degrades.
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable, Sequence

import numpy as np

from cdyn.engine.compiled.constants import (
    CHUNK_SECONDS,
    FORMULATION_METHODS,
    FORMULATIONS,
    ST_DONE,
    ST_EVENT_STOP,
    ST_M_NOT_PD,
    ST_M_SINGULAR,
    ST_PAUSE,
    ST_RANK_CHANGED,
    ST_RESTART,
    ST_STATE_NONFINITE,
    ST_TOO_SMALL,
    STREAM_WINDOW_ROWS,
)
from cdyn.engine.compiled.drivers import JACOBIAN_CALLBACK
from cdyn.engine.compiled.library import CompiledLibrary, partition_arrays, ptr, rank_fields
from cdyn.engine.compiled.structs import ExplicitArgs, Radau5Args, RunState
from cdyn.engine.contract.abi import EVENT_CODES
from cdyn.engine.contract.methods import METHODS as METHOD_RECORDS
from cdyn.engine.formulations import Formulation
from cdyn.engine.formulations.constraint_velocity import REPARTITION_RATIO as CV_REPARTITION_RATIO
from cdyn.engine.integrate.driver import Driver
from cdyn.engine.integrate.events import PROBES_PER_STEP, EventFunctions, EventRecord
from cdyn.engine.integrate.trajectory import CauseKind, FailureCause, Trajectory
from cdyn.engine.interrupts import Interrupted
from cdyn.engine.numeric.dynamics import DynamicsError, RankLossError

#: Steps of the first chunk (each method's record: Radau's steps cost more); later chunks
#: adapt to CHUNK_SECONDS between these bounds.
FIRST_CHUNK_STEPS = {name: m.first_chunk_steps for name, m in METHOD_RECORDS.items()
                     if m.c_entry is not None}
MIN_CHUNK_STEPS, MAX_CHUNK_STEPS = 10, 10**6
#: A kept, degraded dependent set is handed back again when its ratio halves.
KEPT_SET_RATIO_FACTOR = 0.5
#: Rows of the event buffer of one call (C pauses before a step whose events might not
#: fit, so that a chunk of many events costs a few extra calls, never a lost event).
EVENT_BUFFER_ROWS = 256
#: The C codes of the spec's event directions and actions (contract.abi.EVENT_CODES).
_EVENT_CODE = dict(EVENT_CODES)
EVENT_DIRECTION_CODES = {"both": _EVENT_CODE["CDYN_EVENT_BOTH"],
                         "rising": _EVENT_CODE["CDYN_EVENT_RISING"],
                         "falling": _EVENT_CODE["CDYN_EVENT_FALLING"]}
EVENT_ACTION_CODES = {"record": _EVENT_CODE["CDYN_EVENT_RECORD"],
                      "stop": _EVENT_CODE["CDYN_EVENT_STOP"]}


class StreamOverflow(RuntimeError):
    """One step covered more sample times than the stream window holds."""


class StepLog(Sequence):
    """(t, h) of the accepted steps, stored as two arrays (a sequence of tuples to readers)."""

    def __init__(self, t: np.ndarray, h: np.ndarray):
        self.t_values, self.h_values = t, h

    def __len__(self):
        return len(self.t_values)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        return float(self.t_values[k]), float(self.h_values[k])


def _jacobian_callback(jacobian: Callable, ny: int, pending: list):
    """Wrap ``jacobian(t, y) -> (ny, ny) or None`` for the C Radau. An exception cannot
    cross the C frames: numerical trouble returns 1 (C then uses finite differences) and a
    signal's Interrupted is kept in ``pending`` for the driver to raise when C returns."""
    def call(t, y_ptr, J_ptr):
        try:
            y = np.ctypeslib.as_array(y_ptr, shape=(ny,)).copy()
            J = jacobian(t, y)
            if J is None or not np.all(np.isfinite(J)):
                return 1
            np.ctypeslib.as_array(J_ptr, shape=(ny * ny,))[:] = np.asarray(J).ravel()
            return 0
        except (Interrupted, KeyboardInterrupt) as exc:
            pending.append(exc)
            return 1
        except (DynamicsError, ValueError, FloatingPointError, ZeroDivisionError,
                np.linalg.LinAlgError):
            return 1

    return JACOBIAN_CALLBACK(call)


class CompiledDriver(Driver):
    """DOP853, RK45 or Radau IIA in C from (t0, y0) to t1 (see the module docstring).

    Parameters
    ----------
    library : CompiledLibrary
    formulation : Formulation
        ``standard``, ``baumgarte``, ``projection`` (C projects each accepted step's end
        and each sample; the counts are added to the object) or ``constraint-velocity``
        (its dependent set at t0, from ``initial``, is used; when C reports that the set
        has degraded it is re-chosen by the object's ``restart``, counted in
        ``n_restarts`` as on the Python driver). Its ``dynamics.p`` is the parameter
        vector; its ``dynamics.calibration`` of kind "redundant" (dependent constraints)
        makes C solve at the calibrated rank (csrc/uk_rank.c).
    method : str
        A method whose record has a C entry (contract.methods).
    alpha, beta : float
        Baumgarte coefficients.
    jacobian : callable, optional
        ``(t, y) -> (ny, ny) or None`` (ny = 2n, plus 1 for the work W): Radau's analytic
        Jacobian (formulations ``standard`` and ``projection``), called back from C; else
        finite differences in C.
    sink_block : callable, optional
        ``sink_block(t (k,), q (k, n), q_dot (k, n), work (k,) or None)`` receives the
        samples block by block (C fills a window of STREAM_WINDOW_ROWS rows, emptied after
        every call) instead of the Trajectory holding them: memory stays flat in the
        number of samples. Raises
        :class:`StreamOverflow` when one step produced more samples than the window holds
        (the caller then runs again without a sink).
    events : EventFunctions, optional
        The spec's events, which the library evaluates in C (its descriptor's nev: the
        same events in the same order): C locates them on each step's dense output
        (csrc/uk_events.c, the Python driver's rule) into the Trajectory's ``events``; a
        stop event ends the run at its time (status ok, the message names it).
    """

    def __init__(self, library: CompiledLibrary, formulation: Formulation, method: str,
                 t0: float, y0: np.ndarray, t1: float, sample_times: np.ndarray, *,
                 rtol: float, atol: float | np.ndarray, max_steps: int, max_wall_time: float,
                 alpha: float = 1.0, beta: float = 1.0,
                 progress: Callable[[float], None] | None = None,
                 jacobian: Callable | None = None, sink_block: Callable | None = None,
                 events: EventFunctions | None = None):
        name = formulation.name
        if len(events.names if events is not None else ()) != library.n_events:
            raise ValueError(f"the library evaluates {library.n_events} event functions, "
                             f"the run has {0 if events is None else len(events.names)}")
        if method not in FORMULATION_METHODS.get(name, ()):
            raise ValueError(f"the compiled backend has no method {method!r} for {name}")
        sample_times = np.ascontiguousarray(sample_times, dtype=float)
        super().__init__(method, t0, t1, sample_times, max_steps=max_steps,
                         max_wall_time=max_wall_time, progress=progress)
        self.library, self.lib = library, library.lib
        #: Names of the coordinates, for the messages of a failed evaluation.
        self.coordinates = tuple(formulation.dynamics.model.coordinates)
        self.cv = formulation if name == "constraint-velocity" else None
        #: projection: C corrects each accepted step; its counts go back to the object
        #: (the inner formulation of a run with sensitivities)
        self.projection = getattr(formulation, "inner", formulation) \
            if name == "projection" else None
        #: forward sensitivities: k targets, S / sigma after [q, q_dot(, W)] in the state
        #: and the samples (a library view of compiled.sens_library.attach)
        self.n_sensitivities = getattr(library, "n_sensitivities", 0)
        self.sigma = getattr(formulation, "sigma", 1.0)
        # Radau's C driver keeps its Jacobian and factorisations between chunks
        self.radau = METHOD_RECORDS[method].c_workspace
        self.sink_block = sink_block
        self.pending: list = []  # a signal caught inside the Jacobian callback
        self.callback = None
        if self.radau:
            self.traj.jacobian = "finite differences"
            self.traj.newton_solve = "dense LU"
            if name in ("standard", "projection") and jacobian is not None:
                self.callback = _jacobian_callback(jacobian, library.ny, self.pending)
                self.traj.jacobian = "analytic"
        n = self.n = library.n
        #: Sample rows and full states are [q, q_dot], then W when the balance is kept.
        ny, self.nw = library.ny, library.nw
        self.total = len(sample_times)
        self.window = self.total if sink_block is None else \
            max(1, min(self.total, STREAM_WINDOW_ROWS))
        self.samples = np.empty((self.window, ny))
        self.offset = 0  # index in sample_times of samples[0] (always 0 without a sink)
        self.y = np.zeros(ny)  # constraint-velocity's state: n + (n - r) entries (+ W)
        self.y[:len(y0)] = y0
        self.f = np.empty(ny)
        self.index, self.qd_dep = partition_arrays(self.cv, n)
        self.err = np.empty(ny)
        self.p = np.ascontiguousarray(formulation.dynamics.p, dtype=float)
        self._event_arrays(events)
        # atol per state entry (simulate.atol per coordinate): kept alive with the driver,
        # C reads it through run->atol_y at every error norm
        self.atol_y = None if np.ndim(atol) == 0 else np.ascontiguousarray(atol, dtype=float)
        self.run_state = run = RunState(
            t=t0, t1=t1, h_abs=0.0, rtol=rtol,
            atol=float(np.min(atol)), atol_y=None if self.atol_y is None else ptr(self.atol_y),
            alpha=alpha, beta=beta,
            max_steps=max_steps, n_samples=self.window, formulation=FORMULATIONS[name],
            have_f=0, ny=len(y0), work_scale=formulation.work_scale,
            have_g=0, ev_capacity=len(self.ev_t) if events is not None else 0,
            chunk_s=CHUNK_SECONDS,
            **rank_fields(formulation.dynamics.calibration))
        self.dynamics = formulation.dynamics
        first = 0
        while first < self.window and sample_times[first] <= t0:
            self.samples[first] = np.concatenate(
                [*self.cv.state(t0, np.asarray(y0, dtype=float)), y0[len(y0) - self.nw:]]
            ) if self.cv is not None else self.y
            first += 1
        self.first = run.next_sample = first
        self.log_t: list[np.ndarray] = []
        self.log_h: list[np.ndarray] = []
        self.chunk = FIRST_CHUNK_STEPS[method]
        self.memory = None
        self.count = 0

    def _event_arrays(self, events: EventFunctions | None) -> None:
        """The event arrays of the C calls (one-entry placeholders without events: C
        reads none of them when the descriptor's nev is 0)."""
        self.events = events
        nev = len(events.names) if events is not None else 0
        rows = max(EVENT_BUFFER_ROWS, 2 * nev * (PROBES_PER_STEP + 1)) if nev else 1
        self.ev_direction = np.array([EVENT_DIRECTION_CODES[d] for d in events.directions]
                                     if nev else [0], dtype=np.intc)
        self.ev_action = np.array([EVENT_ACTION_CODES[a] for a in events.actions]
                                  if nev else [0], dtype=np.intc)
        self.ev_g = np.zeros(max(nev, 1))
        self.ev_t = np.zeros(rows)
        self.ev_index = np.zeros(rows, dtype=np.intc)
        self.ev_state = np.zeros((rows, 2 * self.n))

    def _collect_events(self) -> None:
        """This call's events from the C buffer into the Trajectory, in time order."""
        events, n = self.events, self.n
        for k in range(int(self.run_state.n_events)):
            i = int(self.ev_index[k])
            self.traj.events.append(EventRecord(
                float(self.ev_t[k]), events.names[i], events.actions[i],
                self.ev_state[k, :n].copy(), self.ev_state[k, n:].copy()))

    # --- the loop -------------------------------------------------------------------
    def _integrate(self) -> None:
        if not np.all(np.isfinite(self.y)):
            raise DynamicsError("initial state is not finite")
        self._prepare()
        run = self.run_state
        while True:
            if self.out_of_budget(run.n_steps if self.t < self.t1 else 0):
                break
            status, elapsed = self._chunk()
            if status == ST_DONE:
                break
            if status == ST_EVENT_STOP:  # C ended the run at the event, its last one
                self.traj.stop(self.traj.events[-1])
                break
            if status == ST_RESTART:
                self._degraded_set()
                continue
            if status == ST_PAUSE:
                if self.progress is not None:
                    self.progress(self.t)
                self.chunk = int(min(max(self.chunk * CHUNK_SECONDS / max(elapsed, 1e-6),
                                         MIN_CHUNK_STEPS), MAX_CHUNK_STEPS))
                continue
            self._fail(status)
            break

    def _prepare(self) -> None:
        """The library's settings for this run (undone by :meth:`_release`)."""
        if self.cv is not None:
            self.lib.cdyn_cv_set_ratio(CV_REPARTITION_RATIO)
        if self.radau:
            self._fresh_radau_memory()
            if self.callback is not None:
                self.lib.cdyn_set_jacobian_callback(self.callback)
        self.lib.cdyn_set_stream_pause(1 if self.sink_block is not None else 0)

    def _chunk(self) -> tuple[int, float]:
        """One call of the C driver: up to ``chunk`` steps; (status, its wall time)."""
        run, lib = self.run_state, self.lib
        run.chunk_end = run.n_steps + self.chunk
        run.n_logged = 0
        buf_t, buf_h = np.empty(self.chunk), np.empty(self.chunk)
        times = self.sample_times[self.offset:] if self.offset else self.sample_times
        arrays = dict(p=ptr(self.p), y=ptr(self.y), f=ptr(self.f), sample_t=ptr(times),
                      samples=ptr(self.samples), step_t=ptr(buf_t), step_h=ptr(buf_h),
                      err_y=ptr(self.err), cv_index=ptr(self.index), cv_qd_dep=ptr(self.qd_dep),
                      ev_direction=ptr(self.ev_direction), ev_action=ptr(self.ev_action),
                      ev_g=ptr(self.ev_g), ev_t=ptr(self.ev_t), ev_index=ptr(self.ev_index),
                      ev_state=ptr(self.ev_state))
        run.n_events = 0
        entry = METHOD_RECORDS[self.method].c_entry
        args = Radau5Args(memory=self.memory, arrays=ExplicitArgs(**arrays)) if self.radau \
            else ExplicitArgs(**arrays)
        tick = time.perf_counter()
        status = getattr(lib, entry)(self.library.md, ctypes.byref(run), ctypes.byref(args))
        elapsed = time.perf_counter() - tick
        if self.sink_block is not None:
            self._flush()
        if self.events is not None:
            self._collect_events()
        if self.pending:
            raise self.pending[0]
        self.log_t.append(buf_t[:run.n_logged])
        self.log_h.append(buf_h[:run.n_logged])
        self.t = run.t
        return status, elapsed

    def _degraded_set(self) -> None:
        """C handed back: constraint-velocity's dependent set degraded at t. Re-choose it
        from the full state there (``err`` holds [q, q_dot]) and restart with the last
        step size, as the Python driver does; or keep it when no set is better."""
        cv, n, t = self.cv, self.n, self.t
        cv.dependent_velocities = self.qd_dep[:len(cv.dependent)]
        # A set that degrades step after step is a rank loss of J = A: the Python driver's
        # rank test, here at each hand-back (raises RankLossError), instead of 10^5
        # re-partitions into the singular point.
        q_now, q_dot_now = self.err[:n].copy(), self.err[n:2 * n].copy()
        cv.dynamics.rank_margin(t, q_now, q_dot_now)
        keep, ratio = cv.degraded_but_best(t, q_now, q_dot_now)
        if keep:
            # No better set: keep this one and hand back only if it degrades further (the
            # Python formulation does not restart here either). C set have_f = 0: the
            # next call re-evaluates f at (t, y).
            self.lib.cdyn_cv_set_ratio(KEPT_SET_RATIO_FACTOR * ratio)
            if self.radau:  # Radau's memory is reset as on a restart
                self._fresh_radau_memory()
            return
        self.lib.cdyn_cv_set_ratio(CV_REPARTITION_RATIO)
        # the work W (the last entry of the current state) runs on through the restart
        work = float(self.y[self.run_state.ny - 1]) * self.run_state.work_scale \
            if self.nw else 0.0
        y_new = cv.restart(t, q_now, q_dot_now, work)
        self.y[:] = 0.0
        self.y[:len(y_new)] = y_new
        self.run_state.ny = len(y_new)
        self.index, self.qd_dep = partition_arrays(cv, n)
        self.traj.n_restarts += 1
        if self.radau:  # a new solver, as the Python driver's make_solver: new f and J
            self._fresh_radau_memory()
        if self.progress is not None:
            self.progress(t)

    def _fail(self, status: int) -> None:
        """The failure of a C status other than done / pause / restart."""
        run, t = self.run_state, self.t
        if status == ST_TOO_SMALL:
            self.traj.fail(f"{self.method} failed at t={t:.17g}: Required step size is less "
                           "than spacing between numbers.")
        elif status == ST_RANK_CHANGED:
            self.traj.fail(*self._rank_change(run.err_t))
        elif status == ST_STATE_NONFINITE:
            bad = np.flatnonzero(~np.isfinite(self.err[:run.ny]))
            self.traj.fail(f"state became non-finite (NaN/Inf) in a step from t={t:.17g} to "
                           f"t={run.err_t:.17g} (state entries {bad.tolist()})")
        else:
            why = self.library.dynamics_message(status, run.err_t, self.err, self.p,
                                                self.coordinates)
            # M failed the same test the Python backend applies: the cause is known, no
            # Python replay is needed to find it.
            cause = FailureCause(CauseKind.SINGULAR_MASS, run.err_t, why) if status in (
                ST_M_NOT_PD, ST_M_SINGULAR) else None
            self.traj.fail(f"stopped at t={t:.17g}: {why}", cause)

    def _rank_change(self, t_err: float) -> tuple[str, FailureCause | None]:
        """(message, cause) of C's rank change at (t_err, err = [q, q_dot]): the Python
        rule's own words and cause at that state, as the Python driver would have stopped
        (at the last accepted time); C's words where the two SVDs fall on either side of
        a threshold (the replay of the last stretch, run.backends, then names the cause)."""
        n, t = self.n, self.t
        q, q_dot = self.err[:n].copy(), self.err[n:2 * n].copy()
        try:  # a rank change inside an evaluation, else a margin lost at an accepted state
            self.dynamics.acceleration(t_err, q, q_dot)
            self.dynamics.rank_margin(t_err, q, q_dot)
        except RankLossError as exc:
            return f"stopped at t={t:.17g}: {exc}", FailureCause(CauseKind.RANK_LOSS, t,
                                                                 str(exc))
        except DynamicsError:
            pass
        why = self.library.dynamics_message(ST_RANK_CHANGED, t_err, self.err, self.p,
                                            self.coordinates)
        return f"stopped at t={t:.17g}: {why}", None

    def _fresh_radau_memory(self) -> None:
        """A new Radau workspace (new f and J, as the Python driver's make_solver)."""
        if self.memory:
            self.lib.cdyn_radau_free(self.memory)
        self.memory = self.lib.cdyn_radau_new(self.library.md)
        if not self.memory:
            raise DynamicsError("out of memory in the compiled backend")

    def _flush(self) -> None:
        """Hand the window's samples to the sink, then reuse the window from the next
        sample time on; refuse (StreamOverflow) if a step skipped sample times."""
        run, n = self.run_state, self.n
        k = int(run.next_sample)
        if k:
            block_t = self.sample_times[self.offset:self.offset + k].copy()
            if self.offset == 0:
                block_t[:self.first] = self.t0
            self.sink_block(block_t, self.samples[:k, :n].copy(),
                            self.samples[:k, n:2 * n].copy(),
                            self.samples[:k, 2 * n] * self.run_state.work_scale
                            if self.nw else None)
        self.offset += k
        run.next_sample = 0
        run.n_samples = min(self.window, self.total - self.offset)
        if self.offset < self.total and self.sample_times[self.offset] <= run.t and \
                k == self.window:
            raise StreamOverflow(f"a step at t={run.t:.17g} covered more than {self.window} "
                                 "sample times")

    # --- the ending -----------------------------------------------------------------
    def _release(self) -> None:
        self.lib.cdyn_set_stream_pause(0)
        if self.callback is not None:  # never leave C holding a pointer into a dead closure
            self.lib.cdyn_set_jacobian_callback(JACOBIAN_CALLBACK())
        if self.memory:
            self.lib.cdyn_radau_free(self.memory)
            self.memory = None
        if self.cv is not None:
            self.cv.dependent_velocities = self.qd_dep[:len(self.cv.dependent)]

    def _finish(self) -> None:
        traj, run, n = self.traj, self.run_state, self.n
        if self.projection is not None:  # here, not in _release: a StreamOverflow re-run
            self.projection.add_counts(int(run.n_projections), int(run.n_proj_failed))
        if self.cv is None:  # y = [q, q_dot] where the run stopped: failure diagnosis
            traj.last_state = (self.y[:n].copy(), self.y[n:2 * n].copy())
        if self.sink_block is None:
            self.count = int(run.next_sample)
            times = self.sample_times[:self.count].copy()
            times[:self.first] = self.t0
            traj.t = times.tolist()
            # (N, n) arrays, not lists of row views: a view per sample cost ~400 MB at 10^6
            # samples for a 32 MB array.
            traj.q = self.samples[:self.count, :n]
            traj.q_dot = self.samples[:self.count, n:2 * n]
            traj.work = self.samples[:self.count, 2 * n] * run.work_scale if self.nw else []
            if self.n_sensitivities:  # (N, k, 2n), as the Python driver's samples
                traj.sensitivities = self.samples[:self.count, 2 * n + self.nw:].reshape(
                    self.count, self.n_sensitivities, 2 * n) * self.sigma
        else:
            if run.next_sample:  # a failure or interruption between flushes
                self._flush()
            self.count = self.offset  # the samples went to the sink; traj.t stays empty
        traj.n_steps = int(run.n_steps)
        traj.stepping_s = float(run.step_s)  # measured in C around each call's stepping
        traj.nfev = int(run.nfev)
        traj.njev, traj.nlu = int(run.njev), int(run.nlu)
        if run.n_jac_fallback:
            traj.jacobian = (f"analytic (finite differences at {int(run.n_jac_fallback)} of "
                             f"{int(run.njev)} evaluations, where it was not finite)")
        if run.newton_banded:
            traj.newton_solve = newton_solve_text(int(run.newton_bandwidth))
        traj.constraint_solve = constraint_solve_text(
            int(run.n_envelope_solves), int(run.n_dense_solves), int(run.n_svd_solves))
        traj.steps = StepLog(np.concatenate(self.log_t) if self.log_t else np.zeros(0),
                             np.concatenate(self.log_h) if self.log_h else np.zeros(0))

    def _samples_taken(self) -> int:
        return self.count


def newton_solve_text(bandwidth: int) -> str:
    """The result's ``newton_solve`` of a banded Radau run: the bandwidths of the n x n
    Schur complement it factors (csrc/uk_banded.c; lower and upper are both b)."""
    return f"banded LU of the n x n Schur complement (lower {bandwidth}, upper {bandwidth})"


def constraint_solve_text(envelope: int, dense: int, svd: int) -> str:
    """The result's ``constraint_solve``: the paths the C solves of A M^-1 A^T took, each
    with its count, the most used first (``none`` when no solve ran: no constraints)."""
    paths = [(count, name) for count, name in (
        (envelope, "envelope Cholesky"), (dense, "dense Cholesky"),
        (svd, "dense rank-revealing SVD")) if count]
    if not paths:
        return "none"
    paths.sort(key=lambda p: -p[0])
    return ", ".join(f"{name} ({count})" for count, name in paths)


def integrate_compiled(library: CompiledLibrary, formulation: Formulation, method: str,
                       t0: float, y0: np.ndarray, t1: float, sample_times: np.ndarray,
                       **options) -> Trajectory:
    """Integrate in C from (t0, y0) to t1; ``options`` as :class:`CompiledDriver`'s.
    Failures (non-finite state or acceleration, step size underflow, work limits) are
    reported in the Trajectory's ``status``/``message`` with the time reached."""
    return CompiledDriver(library, formulation, method, t0, y0, t1, sample_times,
                          **options).run()
