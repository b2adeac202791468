"""The integration driver: a step loop over scipy's OdeSolver classes.

solve_ivp is not used because cdyn must (i) check every accepted state for NaN/Inf itself
(LSODA reports success with NaNs), (ii) bound the work (steps and wall time; solve_ivp has
no max-steps option and LSODA never stops on a finite-time blow-up), (iii) let a
formulation correct the state after a step (projection) or restart it (re-partition), and
(iv) stop promptly and cleanly on SIGINT/SIGTERM with the partial result.
Output values come from each step's dense output, never from interpolating stored steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cdyn.engine.formulations import Formulation
from cdyn.engine.numeric.dynamics import DynamicsError, RankLossError, SingularMassError

#: `simulate.method` names of scipy solver classes ("auto" is resolved by
#: :func:`choose_method`). scipy.integrate is imported when a Python-backend run starts
#: (0.16 s that a compiled run does not pay).
METHODS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")


def solver_class(method: str):
    """The scipy OdeSolver class of a `simulate.method` name."""
    import scipy.integrate

    if method not in METHODS:
        raise KeyError(method)
    return getattr(scipy.integrate, method)


#: Explicit Runge-Kutta methods: their state can be corrected in place after a step.
EXPLICIT_RK = ("DOP853", "RK45")
#: Methods that use a Jacobian.
IMPLICIT = ("Radau", "BDF", "LSODA")
#: Length of the stability interval on the negative real axis, |h lambda| (Hairer-Wanner):
#: a step size pinned near it means the step is limited by stability, not accuracy.
STABILITY_BOUNDARY = {"RK45": 3.3, "DOP853": 6.0}
#: An explicit run is flagged stiff-bound when the median h*rho(J)/boundary exceeds this.
STIFF_BOUND_FRACTION = 0.35
#: Above this first-order size the stiffness diagnostic samples 3 steps instead of 12.
STIFFNESS_FEW_SAMPLES_ABOVE = 64
#: Above this size rho(J) comes from ARPACK instead of dense eigvals. With single-threaded
#: BLAS, dense eigvals took 12 ms at 200 x 200, 55 ms at 400 and 0.34 s at 800 here;
#: importing scipy.sparse.linalg costs ~0.2 s, which a compiled run of the chain at N = 50
#: paid only for this check.
STIFFNESS_DENSE_MAX = 400
#: `auto` picks an implicit method when stiffness ratio * horizon exceeds this.
STIFFNESS_THRESHOLD = 1e4
#: The rank of A is checked at every accepted state (an SVD of the m x n matrix) up to
#: this size m*n, and at every RANK_MONITOR_STRIDE-th one above it (a 200 x 400 SVD costs
#: ~10 ms, more than a step of the right-hand side).
RANK_MONITOR_FULL_SIZE = 4096
RANK_MONITOR_STRIDE = 10
#: Wall-time budget (s) of the Python replay that diagnoses a failed compiled run.
REPLAY_WALL_TIME = 20.0


class Interrupted(Exception):
    """Raised from a signal handler to stop the integration (SIGINT/SIGTERM)."""

    def __init__(self, signal_name: str = "SIGINT", exit_code: int = 130):
        super().__init__(signal_name)
        self.signal_name = signal_name
        self.exit_code = exit_code


#: Signals whose Interrupted has not been handled yet (run.py's handler appends; a driver
#: that handles one clears the list). A handler that fires while a weakref callback or
#: ``__del__`` runs (h5py's object cleanup) has its exception ignored by Python, and the
#: signal would be lost: a SIGTERM during the write went unanswered for the write's whole
#: duration. :func:`raise_pending_signal` raises it at the next safe point.
PENDING_SIGNALS: list[tuple[str, int]] = []


def raise_pending_signal() -> None:
    """Raise Interrupted for a signal whose exception was swallowed, if there is one."""
    if PENDING_SIGNALS:
        name, code = PENDING_SIGNALS[-1]
        PENDING_SIGNALS.clear()
        raise Interrupted(name, code)


@dataclass
class Trajectory:
    """Samples of a run and how it ended.

    Attributes
    ----------
    t : ndarray (N,)
    y : list of ndarray
        Formulation states at the sample times (converted to q, q_dot by the caller).
    status : {"ok", "failed", "interrupted"}
    message : str
    """

    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    q_dot: list[np.ndarray] = field(default_factory=list)
    status: str = "ok"
    message: str = "integration reached t_end"
    t_last: float = math.nan
    n_steps: int = 0
    n_restarts: int = 0
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    interrupt_exit_code: int = 0
    jacobian: str = "not used"
    steps: list = field(default_factory=list)
    #: Smallest sigma_r0(A)/scale seen at the accepted states (inf: not monitored).
    min_rank_margin: float = math.inf
    #: Why a failed run failed, when known: "rank_loss" (A lost rank), "near_rank_loss",
    #: "singular_mass", else "".
    cause: str = ""
    #: (q, q_dot) where the run stopped, when the driver keeps it (the compiled one).
    last_state: tuple | None = None


def output_times(t0: float, t1: float, samples: int | None, every: float | None,
                 times: tuple[float, ...] | None) -> np.ndarray:
    """The sample times of a run (always including t0; t1 where it falls on the grid)."""
    if times is not None:
        return np.asarray(times, dtype=float)
    if every is not None:
        count = int(math.floor((t1 - t0) / every + 1e-9)) + 1
        return t0 + every * np.arange(count)
    return np.linspace(t0, t1, samples or 1001)


def choose_method(rhs: Callable, t0: float, y0: np.ndarray, t1: float) -> tuple[str, str]:
    """Resolve ``method: auto``: Radau when the problem looks stiff at the start, else DOP853.

    The decision uses the eigenvalues of a finite-difference Jacobian of the first-order
    right-hand side at (t0, y0): stiff when max|lambda| * (t1 - t0) > STIFFNESS_THRESHOLD
    and the spread max|lambda| / min nonzero |lambda| exceeds 1e3 (fast modes that must be
    resolved for stability only). |lambda|, not |Re lambda|: an explicit method's
    stability region bounds h|lambda| on the imaginary axis too, so an undamped stiff
    spring makes DOP853 stiff-bound just as a damped one does (issue #5).
    """
    f0 = np.asarray(rhs(t0, y0), dtype=float)
    size = len(y0)
    J = np.empty((size, size))
    for j in range(size):
        h = 1e-7 * max(1.0, abs(y0[j]))
        yj = y0.copy()
        yj[j] += h
        J[:, j] = (np.asarray(rhs(t0, yj), dtype=float) - f0) / h
    if not np.all(np.isfinite(J)):
        return "DOP853", "auto: Jacobian not finite at the start; using DOP853"
    lam = np.linalg.eigvals(J)
    mags = np.abs(lam)
    fast = float(mags.max(initial=0.0))
    nonzero = mags[mags > 1e-8 * max(1.0, mags.max(initial=0.0))]
    spread = float(mags.max() / nonzero.min()) if len(nonzero) else 1.0
    measure = fast * (t1 - t0)
    if measure > STIFFNESS_THRESHOLD and spread > 1e3:
        return "Radau", (f"auto: stiff (max|lambda| = {fast:.3g}, horizon x rate = "
                         f"{measure:.3g}, eigenvalue spread {spread:.3g}); using Radau")
    return "DOP853", (f"auto: not stiff (max|lambda| = {fast:.3g}, horizon x rate = "
                      f"{measure:.3g}, eigenvalue spread {spread:.3g}); using DOP853")


def work_limit_message(n_steps: int, max_steps: int, started: float, max_wall_time: float,
                       t: float) -> str | None:
    """The failure message when a run has used up its step or wall-time budget, else None
    (shared by the Python driver and the compiled one)."""
    if n_steps >= max_steps:
        return f"stopped at t={t:.17g}: reached simulate.max_steps = {max_steps}"
    if time.perf_counter() - started > max_wall_time:
        return f"stopped at t={t:.17g}: exceeded simulate.max_wall_time = {max_wall_time:g} s"
    return None


def integrate(formulation: Formulation, method: str, t0: float, y0: np.ndarray, t1: float,
              sample_times: np.ndarray, *, rtol: float, atol: float, max_steps: int,
              max_wall_time: float, progress: Callable[[float], None] | None = None,
              sink: Callable[[float, np.ndarray, np.ndarray], None] | None = None
              ) -> Trajectory:
    """Integrate from (t0, y0) to t1 and sample at ``sample_times``.

    ``sink(t, q, q_dot)``, when given, receives each sample instead of the Trajectory's
    lists (cdyn.engine.run.simulate streams large outputs to disk through it; issue #9).

    Never raises for numerical trouble: a failure is reported in the Trajectory's status
    and message (where and why), with the samples computed before it.
    """
    traj = Trajectory()
    solver_cls = solver_class(method)
    started = time.perf_counter()
    sample_times = np.asarray(sample_times, dtype=float)
    next_sample = 0
    fun = formulation.rhs

    def record(t, y):
        q, q_dot = formulation.state(t, y)
        if sink is not None:
            sink(float(t), q, q_dot)
            return
        traj.t.append(float(t))
        traj.q.append(np.array(q, dtype=float))
        traj.q_dot.append(np.array(q_dot, dtype=float))

    implicit = method in IMPLICIT
    jac = None
    fallbacks = [0]  # Jacobian evaluations that fell back to finite differences
    if implicit and formulation.has_jacobian:
        def jac(t, y):
            J = formulation.jacobian(t, y)
            if J is None or not np.all(np.isfinite(J)):
                # Not finite at this state (e.g. 0/0 where K is singular): finite
                # differences of the right-hand side instead (issue #5).
                fallbacks[0] += 1
                J = _fd_jacobian(fun, t, y)
            return J
    traj.jacobian = "analytic" if jac is not None else ("finite differences" if implicit
                                                        else "not used")
    steps: list[tuple[float, float]] = []  # (t, h) of accepted steps, for the stiffness check

    def make_solver(t, y, first_step=None):
        kwargs = {"rtol": rtol, "atol": atol}
        if jac is not None:
            kwargs["jac"] = jac
        if first_step is not None and first_step > 0:
            kwargs["first_step"] = min(first_step, t1 - t)
        return solver_cls(fun, t, y, t1, **kwargs)

    y = np.array(y0, dtype=float)
    t = t0
    try:
        if not np.all(np.isfinite(y)):
            raise DynamicsError("initial state is not finite")
        while next_sample < len(sample_times) and sample_times[next_sample] <= t0:
            record(t0, y)
            next_sample += 1
        dynamics = formulation.dynamics
        calibration = dynamics.calibration
        if calibration is not None and calibration.kind == "singular":
            raise DynamicsError(calibration.note)
        monitor_rank = calibration is not None and calibration.kind in ("full", "redundant")
        monitor_stride = 1 if dynamics.m * dynamics.n <= RANK_MONITOR_FULL_SIZE else \
            RANK_MONITOR_STRIDE
        solver = make_solver(t, y)
        while t < t1:
            limit = work_limit_message(traj.n_steps, max_steps, started, max_wall_time, t)
            if limit:
                traj.status, traj.message = "failed", limit
                break
            message = solver.step()
            if solver.status == "failed":
                traj.status = "failed"
                traj.message = f"{method} failed at t={solver.t:.17g}: {message}"
                break
            traj.n_steps += 1
            t_new, y_new = solver.t, solver.y
            steps.append((t_new, t_new - t))
            if not np.all(np.isfinite(y_new)):
                bad = np.flatnonzero(~np.isfinite(y_new))
                traj.status = "failed"
                traj.message = (f"state became non-finite (NaN/Inf) in a step from t={t:.17g} to "
                                f"t={t_new:.17g} (state entries {bad.tolist()})")
                break
            if monitor_rank and traj.n_steps % monitor_stride == 0:
                # Raises DynamicsError on a rank loss, before the samples past it are kept.
                traj.min_rank_margin = min(traj.min_rank_margin, dynamics.rank_margin(
                    t_new, *formulation.state(t_new, y_new)))
            dense = solver.dense_output()
            while next_sample < len(sample_times) and sample_times[next_sample] <= t_new:
                ts = sample_times[next_sample]
                record(ts, y_new if ts == t_new else dense(ts))
                next_sample += 1
            t, y = t_new, y_new
            corrected = formulation.after_step(t, y) if formulation.modifies_state else None
            if corrected is not None and t < t1:
                y = corrected
                if method in EXPLICIT_RK or method == "Radau":
                    # Re-sync in place: the state and its derivative (RK's FSAL stage,
                    # Radau's f); the step size and Radau's Jacobian are kept.
                    solver.y = y
                    solver.f = fun(t, y)
                elif method == "BDF":
                    # BDF keeps the state as the first backward difference.
                    solver.D[0] = y
                    solver.y = y
                else:  # LSODA keeps its state in Fortran: restart it
                    _count(traj, solver)
                    solver = make_solver(t, y, solver.step_size)
                    traj.n_restarts += 1
            elif formulation.needs_restart(t, y) and t < t1:
                q, q_dot = formulation.state(t, y)
                y = formulation.restart(t, q, q_dot)
                _count(traj, solver)
                solver = make_solver(t, y, solver.step_size)
                traj.n_restarts += 1
            if progress is not None:
                progress(t)
    except DynamicsError as exc:
        traj.status, traj.message = "failed", f"stopped at t={t:.17g}: {exc}"
        traj.cause = "rank_loss" if isinstance(exc, RankLossError) else (
            "singular_mass" if isinstance(exc, SingularMassError) else "")
    except (FloatingPointError, ZeroDivisionError, OverflowError, ValueError,
            np.linalg.LinAlgError) as exc:
        # scipy raises ValueError for NaN/Inf inside its linear algebra (Radau, BDF).
        traj.status, traj.message = "failed", f"stopped at t={t:.17g}: {method}: {exc}"
    except (KeyboardInterrupt, Interrupted) as exc:
        PENDING_SIGNALS.clear()  # handled: the partial result is the answer
        name = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
        traj.status, traj.message = "interrupted", f"interrupted by {name} at t={t:.17g}"
        traj.interrupt_exit_code = exc.exit_code if isinstance(exc, Interrupted) else 130
    _count(traj, solver if "solver" in locals() else None)
    if traj.status == "failed" and not traj.cause and "dynamics" in locals():
        _near_singularity(formulation, traj, t, y)
    if fallbacks[0]:
        traj.jacobian = f"analytic ({fallbacks[0]} evaluations by finite differences)"
    traj.t_last = float(t)
    traj.steps = steps
    if traj.status == "ok" and next_sample < len(sample_times):
        traj.status, traj.message = "failed", (
            f"integration ended at t={t:.17g} before the last output time")
    return traj


def state_diagnosis(formulation: Formulation, t: float, q, q_dot) -> tuple[str, str] | None:
    """(text, cause) when the state where a run stopped is singular or near it, else None:
    M singular, A rank-deficient, or A near a rank loss (sigma_r0/sigma_1 < RANK_WATCH).
    A run that used up its budget or its step size approaching such a state (A -> 0 as a
    circle collapses) then says why, not only that the budget ran out."""
    dynamics = formulation.dynamics
    try:
        margin = dynamics.rank_margin(t, np.asarray(q), np.asarray(q_dot))
        dynamics.acceleration(t, np.asarray(q), np.asarray(q_dot))
    except RankLossError as exc:
        return str(exc), "rank_loss"
    except SingularMassError as exc:
        return str(exc), "singular_mass"
    except (DynamicsError, ValueError, FloatingPointError, np.linalg.LinAlgError):
        return None
    if margin < RANK_WATCH:
        cal = dynamics.calibration
        return (f"the constraint Jacobian A is near a rank loss at t={t:.17g} "
                f"(sigma_{cal.rank}/sigma_1 = {margin:.3g} of its start value; the constraint "
                "force needed grows without bound as it falls to 0)"), "near_rank_loss"
    return None


def _near_singularity(formulation: Formulation, traj: Trajectory, t: float, y) -> None:
    """Append :func:`state_diagnosis` at the last accepted state to a failure's message."""
    try:
        q, q_dot = formulation.state(t, y)
    except (DynamicsError, ValueError, FloatingPointError, np.linalg.LinAlgError):
        return
    found = state_diagnosis(formulation, t, q, q_dot)
    if found:
        traj.message += f"; {found[0]}"
        traj.cause = found[1]


#: A failure is said to be near a rank loss when sigma_r0/sigma_1 at its last state is
#: below this (the run stopped, on its step or time budget or a step-size collapse, before
#: the margin reached RANK_LOSS_RCOND: a circle shrinking to a point at t = 1 stopped Radau
#: at t = 0.987, margin 0.013). Only the message changes, not the outcome.
RANK_WATCH = 5e-2
#: Failure causes a Python replay can name for a compiled run.
DIAGNOSED_CAUSES = ("rank_loss", "near_rank_loss", "singular_mass")


def diagnose_failure(formulation: Formulation, traj: Trajectory, *, rtol: float,
                     atol: float, method: str = "DOP853",
                     max_wall_time: float = REPLAY_WALL_TIME) -> tuple[str, str] | None:
    """Why a failed compiled run failed, by replaying its last stretch in Python.

    The C driver stops with the solver's own message ("step size too small"); the Python
    driver also watches the rank of A at every accepted state. Replaying from the last
    sample before the failure up to the failure time (the run's method, the same
    tolerances, at most REPLAY_WALL_TIME) returns (diagnosis, cause) when the replay
    names one of DIAGNOSED_CAUSES, else None."""
    if traj.status != "failed":
        return None
    if traj.last_state is not None:  # the C driver's state where it stopped
        found = state_diagnosis(formulation, traj.t_last, *traj.last_state)
        if found:
            return f"diagnosis at the last state: {found[0]}", found[1]
    if not isinstance(traj.t, list) or not traj.t:
        return None
    t_from, t_to = traj.t[-1], traj.t_last
    if not (math.isfinite(t_to) and t_to > t_from):
        return None
    replay = _replay(formulation, method, t_from, traj.q[-1], traj.q_dot[-1], t_to, rtol,
                     atol, min(max_wall_time, REPLAY_WALL_TIME))
    if replay.cause in DIAGNOSED_CAUSES:
        return f"diagnosis (Python replay from t={t_from:.17g}): {replay.message}", \
            replay.cause
    return None


#: A successful compiled run is audited for a velocity jump between samples: an interval
#: whose velocity change exceeds IMPULSE_FACTOR times that of the intervals two away (and
#: IMPULSE_FLOOR relative to the speeds) is replayed in Python, which watches the rank of
#: A at every step; at most AUDIT_MAX_REPLAYS intervals, the largest jumps first.
IMPULSE_FACTOR = 20.0
IMPULSE_FLOOR = 1e-6
AUDIT_MAX_REPLAYS = 8


def audit_rank(formulation: Formulation, traj: Trajectory, *, rtol: float, atol: float,
               method: str = "DOP853") -> None:
    """Check a compiled run that reported "ok" (or was interrupted) for a rank loss it
    stepped across.

    The C drivers do not watch the rank of A. An integrator that steps across a rank loss
    (tangent constraints) lands on another branch with a velocity jump -- an impulse no
    finite constraint force gives -- and reports success (issue #5). The jump shows in
    the stored velocities (no model evaluation: a vectorized test of the samples), and the
    suspicious intervals are replayed in Python; a rank loss found there turns the run
    into a failure at that time, with the samples after it removed."""
    cal = formulation.dynamics.calibration
    if (traj.status not in ("ok", "interrupted") or cal is None
            or cal.kind not in ("full", "redundant") or not isinstance(traj.t, list)
            or len(traj.t) < 6):
        return
    t = np.asarray(traj.t)
    q, q_dot = np.asarray(traj.q), np.asarray(traj.q_dot)
    dv = np.abs(np.diff(q_dot, axis=0)).max(axis=1)  # (N-1,)
    # The intervals two away on each side: a jump at a sample time splits over the two
    # intervals next to it, which must not serve as each other's reference.
    padded = np.r_[dv[2:4][::-1], dv, dv[-4:-2][::-1]]
    neighbours = np.maximum(padded[:-4], padded[4:])
    floor = IMPULSE_FLOOR * max(np.abs(q_dot).max(), 1.0) + 100 * atol
    ratio = dv / np.maximum(neighbours, floor)
    suspects = np.flatnonzero((ratio > IMPULSE_FACTOR) & (dv > floor))
    suspects = suspects[np.argsort(-ratio[suspects])][:AUDIT_MAX_REPLAYS]
    for k in sorted(suspects.tolist()):
        replay = _replay(formulation, method, t[k], q[k], q_dot[k], t[k + 1], rtol, atol)
        if replay.cause == "rank_loss":
            traj.t, traj.q, traj.q_dot = traj.t[:k + 1], traj.q[:k + 1], traj.q_dot[:k + 1]
            text = (f"the compiled run stepped across a rank loss of A between "
                    f"t={t[k]:.17g} and t={t[k + 1]:.17g} (a velocity jump; its samples "
                    f"after it are dropped); Python replay: {replay.message}")
            if traj.status == "interrupted":  # keep the interruption, drop the garbage
                traj.message = f"{traj.message}; {text}"
            else:
                traj.status, traj.message = "failed", text
                traj.t_last = float(t[k])
            traj.cause = "rank_loss"
            return


def _replay(formulation, method, t_from, q, q_dot, t_to, rtol, atol,
            max_wall_time: float = REPLAY_WALL_TIME) -> Trajectory:
    """The Python driver (which watches the rank) over [t_from, t_to], with the run's
    method (stiff runs stay cheap) where scipy has it, else DOP853."""
    y = formulation.initial(t_from, np.asarray(q), np.asarray(q_dot))
    method = method if method in METHODS else "DOP853"
    return integrate(formulation, method, t_from, y, t_to, np.zeros(0), rtol=rtol,
                     atol=atol, max_steps=10**7, max_wall_time=max_wall_time)


#: A note says that atol, not rtol, sets a component's accuracy when atol / max|y_i|
#: exceeds this multiple of rtol (and TOLERANCE_NOTE_FLOOR): e.g. the car axis problem in
#: units where lengths are 1e-8 with atol = 1e-12 runs "ok" but only to 1e-4 relative.
TOLERANCE_NOTE_FACTOR = 1e3
TOLERANCE_NOTE_FLOOR = 1e-6


def tolerance_note(names: list[str], values: np.ndarray, rtol: float, atol: float) -> str:
    """A note naming the components whose relative accuracy atol limits ('' if none).

    Parameters
    ----------
    names : list of str, length k
    values : ndarray, shape (N, k)
        The stored samples of those components.
    """
    if not len(values):
        return ""
    scale = np.nanmax(np.abs(values), axis=0)
    limit = max(TOLERANCE_NOTE_FACTOR * rtol, TOLERANCE_NOTE_FLOOR)
    # Components no larger than ~atol are zero up to noise (x_dot = 0 of Example 6D):
    # there is no relative accuracy to speak of, so they are not named.
    bad = [(name, float(atol / s)) for name, s in zip(names, scale, strict=True)
           if np.isfinite(s) and s > 10 * atol and atol / s > limit]
    if not bad:
        return ""
    worst = max(bad, key=lambda x: x[1])
    listed = ", ".join(name for name, _ in bad[:6]) + (", ..." if len(bad) > 6 else "")
    return (f"atol = {atol:g} is large against the size of {listed} (max |{worst[0]}| = "
            f"{atol / worst[1]:.3g}): their error is controlled by atol alone, to about "
            f"{worst[1]:.1g} relative, not rtol = {rtol:g}; scale atol to the values "
            "(e.g. rtol x their size)")


def _count(traj: Trajectory, solver) -> None:
    if solver is None:
        return
    traj.nfev += int(getattr(solver, "nfev", 0))
    traj.njev += int(getattr(solver, "njev", 0))
    traj.nlu += int(getattr(solver, "nlu", 0))


def stiffness_check(formulation: Formulation, method: str, traj: Trajectory,
                    samples: int = 12, rhs: Callable | None = None,
                    fd_jacobian: Callable | None = None
                    ) -> tuple[float | None, bool, str]:
    """Is an explicit run stiff-bound (its step size limited by stability, not accuracy)?

    At up to ``samples`` accepted steps spread over the run, the spectral radius rho of the
    first-order Jacobian (analytic when available, else finite differences; always finite
    differences of ``rhs`` when it is given, e.g. the compiled backend's) is multiplied
    by the step size and compared with the method's stability boundary.
    ``fd_jacobian(t, y)``, when given, is that finite-difference Jacobian of ``rhs``
    computed in one call (the compiled backend's: 2n + 1 evaluations in C instead of as
    many calls through ctypes; 3 x 200 of them were 12 ms of a 0.26 s chain run).

    Returns
    -------
    (indicator, stiff_bound, note)
        indicator = median of h * rho / boundary (None when not applicable).
    """
    boundary = STABILITY_BOUNDARY.get(method)
    if boundary is None or len(traj.steps) < 20 or not traj.t:
        return None, False, ""
    times = np.asarray(traj.t)
    if 2 * len(traj.q[0]) > STIFFNESS_FEW_SAMPLES_ABOVE:
        samples = min(samples, 3)
    picks = np.linspace(len(traj.steps) // 10, len(traj.steps) - 1, samples).astype(int)
    ratios = []
    for k in picks:
        t_k, h_k = traj.steps[k]
        i = int(np.clip(np.searchsorted(times, t_k), 0, len(times) - 1))
        y = formulation.initial(times[i], traj.q[i], traj.q_dot[i]) if formulation.name in (
            "standard", "projection", "baumgarte") else None
        if y is None:
            return None, False, ""
        J = formulation.jacobian(times[i], y) if rhs is None and formulation.has_jacobian \
            else None
        if J is None and fd_jacobian is not None:
            try:
                J = fd_jacobian(times[i], y)
            except DynamicsError:
                continue
        if J is None:
            J = _fd_jacobian(rhs or formulation.rhs, times[i], y)
        if not np.all(np.isfinite(J)):
            continue
        ratios.append(h_k * _spectral_radius(J) / boundary)
    if not ratios:
        return None, False, ""
    indicator = _median(ratios)
    if indicator > STIFF_BOUND_FRACTION:
        return indicator, True, (
            f"{method} looks stiff-bound: its steps sit at {indicator:.2f} of the stability "
            f"boundary (median h*rho(J)/{boundary:g}); the step size is limited by stability, "
            "not accuracy. Use method: Radau (or auto).")
    return indicator, False, ""


def _median(values: list[float]) -> float:
    """np.median's value for a short list (np.median imports numpy.ma: 17 ms a process)."""
    s = sorted(values)
    k = len(s) // 2
    return float(s[k]) if len(s) % 2 else float((s[k - 1] + s[k]) / 2)


def _spectral_radius(J: np.ndarray) -> float:
    if J.shape[0] > STIFFNESS_DENSE_MAX:
        from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

        try:
            lam = eigs(J, k=1, which="LM", return_eigenvectors=False, tol=1e-3)
            return float(np.abs(lam).max())
        except (ArpackNoConvergence, ArpackError):
            pass
    return float(np.max(np.abs(np.linalg.eigvals(J)), initial=0.0))


def _fd_jacobian(rhs, t, y) -> np.ndarray:
    f0 = np.asarray(rhs(t, y), dtype=float)
    J = np.empty((len(y), len(y)))
    for j in range(len(y)):
        h = 1e-7 * max(1.0, abs(y[j]))
        yj = y.copy()
        yj[j] += h
        J[:, j] = (np.asarray(rhs(t, yj), dtype=float) - f0) / h
    return J
