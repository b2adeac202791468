"""`cdyn run`: consistent initial data, integration of Eq. (5), drift metrics, HDF5 result."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import platform
import shlex
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.compiled import backend as compiled
from cdyn.engine.errors import CdynError, Problem, SpecError, UsageError
from cdyn.engine.formulations import FORMULATIONS
from cdyn.engine.integrate.driver import (
    IMPLICIT,
    METHODS,
    PENDING_SIGNALS,
    Interrupted,
    Trajectory,
    audit_rank,
    choose_method,
    diagnose_failure,
    integrate,
    output_times,
    raise_pending_signal,
    stiffness_check,
    tolerance_note,
)
from cdyn.engine.numeric.dynamics import ConstrainedDynamics, DynamicsError
from cdyn.engine.numeric.initial import consistent_initial_state, constraint_labels, project
from cdyn.engine.spec.options import BACKEND_NAMES, METHOD_NAMES, SimulateOptions

if TYPE_CHECKING:  # sympy: imported where a model is derived (a warm run derives none)
    from collections.abc import Callable

    from cdyn.engine.numeric.initial import InitialState
    from cdyn.engine.numeric.interface import NumericModel
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.spec.document import Spec

FORMAT = "cdyn.run"
FORMAT_VERSION = 1
CHECKPOINT_FORMAT = "cdyn.checkpoint"
#: `cdyn run` streams samples through disk (engine/results.py ArraySpool) above this many
#: output times: measured peak RSS grew by ~400 MB per 10^6 samples (n = 2) when every
#: sample was a Python list entry of small arrays (issue #9).
STREAM_MIN_SAMPLES = 100_000
#: Rows per block of the streamed post-processing and write.
STREAM_BLOCK_ROWS = 65536


@dataclass
class RunRequest:
    """Command-line overrides of the spec's `simulate` section (None = keep)."""

    method: str | None = None
    rtol: float | None = None
    atol: float | None = None
    t_end: float | None = None
    formulation: str | None = None
    backend: str | None = None
    #: ``--set`` overrides as given (already applied to the spec; recorded for provenance).
    overrides: dict | None = None


@dataclass
class Checkpoint:
    """Segment-by-segment integration with a restart file (``--checkpoint-every``).

    Attributes
    ----------
    every : float
        Simulated time between checkpoints; the integrator is restarted at every boundary
        t_start + k * every, in an uninterrupted run and in a resumed one alike, so that a
        resumed run is bit-identical to the uninterrupted checkpointed run (and equal to a
        plain run to the tolerance only: the restarts change the step sequence).
    path : Path
        The checkpoint file (written atomically after each segment).
    resume : bool
        Start from ``path`` when it exists and was written for the same input.
    """

    every: float
    path: Path
    resume: bool = False
    resumed_from: float | None = None


class RunInterrupted(CdynError):
    """SIGINT/SIGTERM outside the integration (setup or the write): nothing new was
    written and an earlier result under the same name is intact. Exit 130/143."""

    def __init__(self, exc: Interrupted, stage: str):
        self.exit_code = exc.exit_code
        super().__init__(f"interrupted by {exc.signal_name} during {stage}; no result "
                         "written (an earlier result under that name is kept)")


@dataclass
class RunResult:
    status: str
    message: str
    exit_code: int
    output: Path | None
    summary: dict = field(default_factory=dict)


def resolve_options(spec: Spec, request: RunRequest) -> SimulateOptions:
    """Apply command-line overrides, refusing bad values as bad input (exit 2)."""
    problems = []
    changes = {}
    if request.method is not None:
        if request.method not in METHOD_NAMES:
            problems.append(Problem("--method", f"unknown method '{request.method}'; expected "
                                    f"one of: {', '.join(METHOD_NAMES)}"))
        changes["method"] = request.method
    if request.formulation is not None:
        if request.formulation not in FORMULATIONS:
            problems.append(Problem("--formulation", f"unknown formulation "
                                    f"'{request.formulation}'; expected one of: "
                                    f"{', '.join(FORMULATIONS)}"))
        changes["formulation"] = request.formulation
    if request.backend is not None:
        if request.backend not in BACKEND_NAMES:
            problems.append(Problem("--backend", f"unknown backend '{request.backend}'; "
                                    f"expected one of: {', '.join(BACKEND_NAMES)}"))
        changes["backend"] = request.backend
    for key in ("rtol", "atol"):
        value = getattr(request, key)
        if value is not None:
            if not (value > 0 and np.isfinite(value)):
                problems.append(Problem(f"--{key}", f"must be a positive number, got {value:g}"))
            changes[key] = value
    if request.t_end is not None:
        changes["t_end"] = request.t_end
        if not request.t_end > spec.simulate.t_start:
            problems.append(Problem("--t-end", f"must be greater than t_start "
                                    f"({spec.simulate.t_start:g}), got {request.t_end:g}"))
    options = dataclasses.replace(spec.simulate, **changes)
    if options.formulation == "projection" and options.method == "LSODA":
        problems.append(Problem("--method" if request.method else "simulate.method",
                                "the projection formulation corrects the solver's state after "
                                "every step, which LSODA (Fortran state) cannot take; use "
                                "DOP853, RK45, Radau or BDF"))
    if problems:
        raise SpecError(spec.source, problems)
    return options


class _SignalGuard:
    """Turn SIGTERM (and SIGINT) into :class:`Interrupted` while integrating, so that a
    scheduler's SIGTERM stops the run cleanly with the partial result (Python's default
    SIGTERM action skips ``finally``)."""

    def __enter__(self):
        self.previous = {}
        # A handler's Interrupted raised inside a weakref callback or __del__ is ignored by
        # Python and printed as "Exception ignored in ..."; it is kept in PENDING_SIGNALS
        # and raised at the next safe point, so the printout would only break the one-line
        # error. Other unraisable exceptions still go to the previous hook.
        self.previous_hook = sys.unraisablehook

        def hook(unraisable, previous=self.previous_hook):
            if not isinstance(unraisable.exc_value, (Interrupted, KeyboardInterrupt)):
                previous(unraisable)

        sys.unraisablehook = hook
        for sig, name, code in ((signal.SIGTERM, "SIGTERM", 143), (signal.SIGINT, "SIGINT", 130)):
            try:
                self.previous[sig] = signal.signal(sig, self._handler(name, code))
            except ValueError:  # not in the main thread
                pass
        return self

    @staticmethod
    def _handler(name, code):
        def handler(signum, frame):
            PENDING_SIGNALS.append((name, code))
            raise Interrupted(name, code)
        return handler

    def __exit__(self, *exc):
        for sig, prev in self.previous.items():
            signal.signal(sig, prev)
        sys.unraisablehook = self.previous_hook
        return False


class _Progress:
    """A one-line progress display on a terminal (simulated time, rate, ETA)."""

    def __init__(self, t0: float, t1: float, enabled: bool):
        self.t0, self.t1 = t0, t1
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()
        self.last = 0.0

    def __call__(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.25:
            return
        self.last = now
        done = (t - self.t0) / (self.t1 - self.t0)
        elapsed = now - self.start
        eta = elapsed * (1 - done) / done if done > 0 else float("nan")
        rate = (t - self.t0) / elapsed if elapsed > 0 else 0.0
        sys.stderr.write(f"\r  t = {t:.6g} / {self.t1:.6g}  {100 * done:5.1f}%  "
                         f"{rate:.3g} s/s  ETA {eta:.1f} s ")
        sys.stderr.flush()

    def close(self):
        if self.enabled and self.last:
            sys.stderr.write("\r" + " " * 70 + "\r")
            sys.stderr.flush()


@dataclass
class Simulation:
    """Everything a run computed, before anything is written."""

    spec: Spec
    state: object
    traj: object
    data: dict
    metrics: dict
    solver_info: dict
    notes: list
    #: input_sha256 and the canonical input document it hashes (see :func:`input_digest`).
    inputs: dict = field(default_factory=dict)
    #: The numeric model run (its sizes and names lay out the result file).
    model: object = None
    #: The compiled library the integration ran on (its cache key), None on Python.
    library: str | None = None

    def close(self) -> None:
        """Release the spool files of a streamed run (no-op for an in-memory one)."""
        from cdyn.engine.io.hdf5 import ArraySpool

        spools = [v for v in self.data.values() if isinstance(v, ArraySpool)]
        if isinstance(self.traj.t, _SpoolView):
            spools.append(self.traj.t.spool)
        for spool in spools:
            spool.close()

    @property
    def exit_code(self) -> int:
        return {"ok": 0, "failed": 3}.get(self.traj.status,
                                          self.traj.interrupt_exit_code or 130)


def checkpoint_path(output: Path) -> Path:
    """The checkpoint file of a result: ``<stem>.checkpoint.h5`` next to it."""
    output = Path(output)
    return output.with_name(f"{output.stem}.checkpoint.h5")


def run(spec: Spec, output: Path | None = None, request: RunRequest | None = None,
        progress: bool = True, checkpoint_every: float | None = None, resume: bool = False,
        command_line: list[str] | None = None, model: NumericModel | None = None,
        state: InitialState | None = None,
        on_simulation: Callable[[Simulation], None] | None = None) -> RunResult:
    """Run one spec and write its HDF5 result (see the module docstring).

    Parameters
    ----------
    checkpoint_every : float, optional
        Integrate segment by segment and write a checkpoint (atomically) every this much
        simulated time (see :class:`Checkpoint`).
    resume : bool
        Continue from the checkpoint of ``output`` when there is one for the same input
        (else start from t_start; the notes say which). Needs ``checkpoint_every``.
    command_line : list of str, optional
        Recorded in the result (default ``sys.argv``).
    model, state : optional
        As :func:`simulate` (a warm run passes both, see engine/warm.py).
    on_simulation : callable, optional
        Called with the finished :class:`Simulation` before the write (engine/warm.py
        keeps what a warm run of the same input needs).

    Raises
    ------
    SpecError, UsageError
        Bad options, inconsistent/impossible initial data, a checkpoint of another input,
        an unwritable output (nothing is written; an earlier result is kept).
    RunInterrupted
        SIGINT/SIGTERM before the integration or during the write (nothing written).
    """
    output = Path(output) if output is not None else Path("outputs") / f"{spec.name}.h5"
    checkpoint = None
    if checkpoint_every is not None:
        if not (checkpoint_every > 0 and math.isfinite(checkpoint_every)):
            raise UsageError(f"--checkpoint-every: must be a positive number, got "
                             f"{checkpoint_every:g}")
        checkpoint = Checkpoint(float(checkpoint_every), checkpoint_path(output), resume)
    elif resume:
        raise UsageError("--resume needs --checkpoint-every (the same value as the run "
                         "that wrote the checkpoint)")
    # Signals outside the integration (derivation, write) abort cleanly: the write's
    # temporary is removed and an earlier result stays (Python's default SIGTERM would
    # leave the temporary behind and skip every `finally`).
    stage = "setup or post-processing"
    import h5py  # noqa: F401  (now, not after a signal: the stop latency excludes its import)
    PENDING_SIGNALS.clear()
    with _SignalGuard():
        try:
            sim = simulate(spec, request, progress, model=model, checkpoint=checkpoint,
                           stream=True, state=state)
            if on_simulation is not None:
                on_simulation(sim)
            traj = sim.traj
            summary = {
                "spec": spec.name, "status": traj.status, "message": traj.message,
                "output": str(output), "n_samples": len(traj.t), "metrics": sim.metrics,
                "solver": sim.solver_info,
                "initial": {"solved": sim.state.solved, "notes": sim.notes,
                            "moved": [list(m) for m in sim.state.moved]},
                "input_sha256": sim.inputs.get("input_sha256", ""),
            }
            stage = "the write"
            provenance = {
                **sim.inputs,
                "overrides": json.dumps((request.overrides if request else None) or {},
                                        sort_keys=True),
                "command_line": shlex.join(sys.argv if command_line is None
                                           else command_line),
                "platform": platform.platform(), "machine": platform.machine(),
                "checkpoint_every": checkpoint.every if checkpoint else 0.0,
                "resumed_from": (checkpoint.resumed_from if checkpoint and
                                 checkpoint.resumed_from is not None else math.nan),
            }
            try:
                _write(output, spec, sim.model, sim.state, traj, sim.data, sim.metrics,
                       sim.solver_info, sim.notes, provenance)
            finally:
                sim.close()
        except Interrupted as exc:
            PENDING_SIGNALS.clear()
            raise RunInterrupted(exc, stage) from None
    if checkpoint is not None and traj.status == "ok":
        # The result holds everything the checkpoint did: a later --resume starts afresh.
        with contextlib.suppress(OSError):
            checkpoint.path.unlink()
    return RunResult(traj.status, traj.message, sim.exit_code, output, summary)


def input_digest(spec: Spec, options: SimulateOptions,
                 checkpoint: Checkpoint | None = None) -> dict:
    """The hash of everything that determines a run's data.

    The spec text, the parameter values after ``--set`` (as exact hex floats), the resolved
    simulate options (command-line overrides applied), the output options, the checkpoint
    interval (restarts change the data) and cdyn's version form a canonical JSON document;
    its SHA-256 is ``input_sha256``. The version is in because another cdyn may compute
    other values: a checkpoint written by it must not be resumed.
    """
    doc = {
        "spec_text": spec.text,
        "cdyn_version": __version__,
        "parameters": {k: float(v).hex() for k, v in spec.parameter_values.items()},
        "simulate": dataclasses.asdict(options),
        "output": dataclasses.asdict(spec.output),
        "checkpoint_every": checkpoint.every if checkpoint is not None else None,
    }
    text = json.dumps(doc, sort_keys=True, default=str)
    doc.pop("spec_text")  # stored on its own (spec_text attribute)
    return {"input_sha256": hashlib.sha256(text.encode()).hexdigest(),
            "input": json.dumps(doc, sort_keys=True, default=str)}


def simulate(spec: Spec, request: RunRequest | None = None, progress: bool = False,
             model: NumericModel | None = None, checkpoint: Checkpoint | None = None,
             stream: bool = False, state: InitialState | None = None) -> Simulation:
    """Initial data, integration and post-processing of one run (nothing written).

    Parameters
    ----------
    model : LambdifiedModel, optional
        A model compiled earlier for the same spec (reused by batch tools); its setup
        time is then not counted again.
    checkpoint : Checkpoint, optional
        Integrate segment by segment, writing (and on resume reading) its file.
    stream : bool
        Above STREAM_MIN_SAMPLES output times, keep the samples and the post-processed
        datasets on disk (``data`` then holds :class:`~.results.ArraySpool` objects, which
        :func:`run`'s writer reads block by block) instead of in memory. Not with a
        checkpoint or ``q_recovered`` (whose dependent set is chosen over the whole run).
    state : InitialState, optional
        The consistent initial state, when already known for this spec and model (a warm
        run: :func:`consistent_initial_state` computed it in an earlier process, with the
        compiled library's functions; a run on the Python backend solves it again).
    """
    options = resolve_options(spec, request or RunRequest())
    started = time.perf_counter()
    if model is None:
        from cdyn.engine.model.system import ConstrainedSystem
        from cdyn.engine.numeric.lambdified import LambdifiedModel

        model = LambdifiedModel(ConstrainedSystem(spec))
    backend, backend_note = _select_backend(spec, model, options, options.method)
    if backend is None:
        # A given state was computed with the compiled library's constraint functions
        # (engine/warm.py keeps only those); on Python a cold run solves it with the
        # lambdified ones, which may round differently: solve it again, the same way.
        return _simulate(spec, options, model, None, backend_note, progress, started,
                         checkpoint, stream, None)
    backend.install(model)
    try:
        return _simulate(spec, options, model, backend, backend_note, progress, started,
                         checkpoint, stream, state)
    finally:
        backend.uninstall(model)  # a model reused by a later Python run stays pure


def _simulate(spec, options, model, backend, backend_note, progress, started,
              checkpoint=None, stream=False, state=None) -> Simulation:
    p = model.p
    inputs = input_digest(spec, options, checkpoint)
    if state is None:
        state = consistent_initial_state(model)  # may raise SpecError: nothing written
    dynamics = ConstrainedDynamics(model, p)
    formulation = FORMULATIONS[options.formulation](dynamics, options)
    t0, t1 = options.t_start, options.t_end
    rhs = formulation.rhs
    if backend is not None:
        dynamics.evaluate_terms = backend.terms
        rhs = backend.rhs_function(p, options.formulation, options.baumgarte_alpha,
                                   options.baumgarte_beta, partition=formulation)
    try:
        if backend is None:
            model.dynamics  # noqa: B018  (generate the code now, so setup time is honest)
        calibration = dynamics.calibrate_rank(t0, state.q0, state.q_dot0)
        rank0 = calibration.rank
        y0 = formulation.initial(t0, state.q0, state.q_dot0)
        method, method_note = options.method, ""
        python_reason = None  # why a run selected for the compiled backend goes to Python
        if method == "auto":
            method, method_note = choose_method(rhs, t0, y0, t1)
            if backend is not None:
                python_reason = compiled.applicability(options.formulation, method)
        if backend is not None and not python_reason and \
                calibration.kind in ("redundant", "singular"):
            # The C driver has no rank calibration (dependent constraints would be solved
            # at the numerical rank, a singular start would not be diagnosed): issue #5.
            python_reason = (f"rank A = {rank0} < m = {model.m} at the start: the "
                             "rank-calibrated Moore-Penrose solve runs on the Python backend")
        if backend is not None and python_reason:
            backend_note = f"python ({python_reason})"
            backend.uninstall(model)
            backend, rhs = None, formulation.rhs
            dynamics.evaluate_terms = None
            model.dynamics  # noqa: B018
        if method in IMPLICIT and formulation.has_jacobian:
            dynamics.prepare_jacobian()  # setup time, not integration time
    except DynamicsError as exc:
        raise SpecError(spec.source, [Problem("initial", f"cannot start: {exc}",
                                              spec.lines.get("initial"))]) from None
    setup_s = time.perf_counter() - started

    times = output_times(t0, t1, spec.output.samples, spec.output.every, spec.output.times)
    display = _Progress(t0, t1, progress)
    integrate_started = time.perf_counter()

    def span(ta, ya, tb, sample_times, max_steps, max_wall_time):
        """One call of the backend's driver from (ta, ya) to tb."""
        if backend is not None:
            def run_compiled(sink_block):
                return compiled.integrate(
                    backend, p, options.formulation, ta, ya, tb, sample_times,
                    rtol=options.rtol, atol=options.atol, max_steps=max_steps,
                    max_wall_time=max_wall_time, alpha=options.baumgarte_alpha,
                    beta=options.baumgarte_beta, progress=display, method=method,
                    partition=formulation,
                    jacobian=formulation.jacobian if formulation.has_jacobian else None,
                    sink_block=sink_block)

            nonlocal spool
            if spool is None:
                tr = run_compiled(None)
            else:
                try:  # samples straight to disk: flat memory (issue #9)
                    tr = run_compiled(lambda t, q, q_dot: spool.extend(
                        np.column_stack([t, q, q_dot])))
                except compiled.StreamOverflow:
                    # One step covered more sample times than the window holds: run
                    # again in memory (the step sequence is the same), into a new spool.
                    from cdyn.engine.io.hdf5 import ArraySpool

                    spool.close()
                    spool = ArraySpool(1 + 2 * model.n, STREAM_BLOCK_ROWS)
                    tr = run_compiled(None)
            dynamics.n_evaluations += tr.nfev
            # The C driver does not watch the rank of A: a Python replay of the last
            # stretch names a rank loss as the cause of its failure (issue #5).
            diagnosis = diagnose_failure(formulation, tr, rtol=options.rtol,
                                         atol=options.atol, method=method,
                                         max_wall_time=max_wall_time)
            if diagnosis:
                tr.message, tr.cause = f"{tr.message}; {diagnosis[0]}", diagnosis[1]
            audit_rank(formulation, tr, rtol=options.rtol, atol=options.atol, method=method)
            return tr
        return integrate(formulation, method, ta, ya, tb, sample_times, rtol=options.rtol,
                         atol=options.atol, max_steps=max_steps,
                         max_wall_time=max_wall_time, progress=display,
                         **({"sink": sink} if sink is not None else {}))

    spool = sink = None
    if stream and checkpoint is None and len(times) > STREAM_MIN_SAMPLES and \
            "q_recovered" not in spec.output.include:
        from cdyn.engine.io.hdf5 import ArraySpool

        spool = ArraySpool(1 + 2 * model.n, STREAM_BLOCK_ROWS)

        def sink(t, q, q_dot):
            spool.append(np.concatenate(([t], q, q_dot)))

    with _SignalGuard():
        try:
            if checkpoint is None:
                traj = span(t0, y0, t1, times, options.max_steps, options.max_wall_time)
            else:
                traj = _integrate_segments(span, formulation, t0, y0, t1, times, options,
                                           checkpoint, inputs["input_sha256"])
        finally:
            display.close()
    integrate_s = time.perf_counter() - integrate_started
    if spool is not None:
        _attach_spool(traj, spool, model.n)
    checkpoint_note = ""
    if checkpoint is not None:
        checkpoint_note = (
            f"checkpointed every {checkpoint.every:g} (integrator restarted at each boundary)"
            + (f"; resumed from t={checkpoint.resumed_from:.17g}"
               if checkpoint.resumed_from is not None else ""))

    residuals = backend.residuals if backend is not None else None
    if spool is not None:
        data = _post_process_streamed(spec, model, dynamics, traj, residuals)
    else:
        data = _post_process(spec, model, dynamics, traj, residuals)
    notes = list(state.notes)
    if checkpoint_note:
        notes.append(checkpoint_note)
    fd_jacobian = None
    if backend is not None:
        def fd_jacobian(t, y):
            return backend.jacobian(t, y, p, analytic=False, formulation=options.formulation,
                                    alpha=options.baumgarte_alpha,
                                    beta=options.baumgarte_beta)
    stiffness, stiff_bound, stiff_note = stiffness_check(
        formulation, method, traj, rhs=rhs if backend is not None else None,
        fd_jacobian=fd_jacobian)
    if stiff_note:
        notes.append(stiff_note)
    if calibration.note:
        notes.append(calibration.note)
    if len(traj.t):
        names = list(spec.coordinates) + [c + "_dot" for c in spec.coordinates]
        note = tolerance_note(names, _column_max_abs(data["q"], data["q_dot"], model.n),
                              options.rtol, options.atol)
        if note:
            notes.append(note)
    if method_note:
        notes.append(method_note)
    total_s = time.perf_counter() - started
    solver_info = {
        "method": method, "method_requested": options.method,
        "formulation": options.formulation, "formulation_description": formulation.description,
        "rtol": options.rtol, "atol": options.atol, "nfev": traj.nfev,
        "n_rhs_evaluations": dynamics.n_evaluations, "njev": traj.njev, "nlu": traj.nlu,
        "n_steps": traj.n_steps, "n_restarts": traj.n_restarts, "t_start": t0, "t_end": t1,
        "t_reached": traj.t_last, "setup_s": setup_s, "integrate_s": integrate_s,
        "total_s": total_s, "max_steps": options.max_steps,
        "max_wall_time": options.max_wall_time, "rank_A_initial": rank0, "m": model.m,
        "jacobian": traj.jacobian, "stiff_bound": stiff_bound,
        "backend": "compiled" if backend is not None else "python",
        "backend_note": backend_note,
        "backend_cache": ("hit" if backend.cache_hit else "miss") if backend is not None
        else "not used",
        "backend_build_s": backend.build_s if backend is not None else 0.0,
        "stiffness_indicator": stiffness,
        **formulation.info(),
    }
    metrics = data.pop("metrics")
    return Simulation(spec, state, traj, data, metrics, solver_info, notes, inputs, model,
                      backend.key if backend is not None else None)


def _integrate_segments(span, formulation, t0, y0, t1, times, options: SimulateOptions,
                        checkpoint: Checkpoint, input_sha256: str) -> Trajectory:
    """Integrate [t0, t1] in segments of ``checkpoint.every``, restarting the integrator at
    every boundary from the boundary state and writing a checkpoint after each segment.

    The restart state is taken from (q, q_dot) at the boundary, which the checkpoint
    stores exactly (float64), so the resumed and the uninterrupted run do the same
    arithmetic from there on. Step and wall-time budgets are shared by all segments.
    """
    every = checkpoint.every
    count = max(1, math.ceil((t1 - t0) / every - 1e-9))
    # t0 + k * every (not a running sum): the same boundaries in every run.
    bounds = [t0 + k * every for k in range(count)] + [t1]
    traj = Trajectory()
    first, y, wall_before = 0, np.array(y0, dtype=float), 0.0
    if checkpoint.resume:
        saved = _read_checkpoint(checkpoint.path, input_sha256)
        if saved is not None:
            first, traj, wall_before = saved["segment"], saved["traj"], saved["wall_s"]
            checkpoint.resumed_from = bounds[first]
            y = formulation.initial(bounds[first], saved["q"], saved["q_dot"])
    started = time.perf_counter()
    for k in range(first, count):
        ta, tb = bounds[k], bounds[k + 1]
        inside = times[(times < tb) & (times > ta)] if k else times[times < tb]
        boundary_is_sample = bool(np.any(times == tb))
        steps_left = options.max_steps - traj.n_steps
        wall_left = options.max_wall_time - wall_before - (time.perf_counter() - started)
        seg = span(ta, y, tb, np.append(inside, tb), max(steps_left, 0), wall_left)
        keep = [i for i, ts in enumerate(seg.t) if ts < tb or boundary_is_sample]
        traj.t.extend(seg.t[i] for i in keep)
        traj.q.extend(np.array(seg.q[i], dtype=float) for i in keep)
        traj.q_dot.extend(np.array(seg.q_dot[i], dtype=float) for i in keep)
        for key in ("n_steps", "n_restarts", "nfev", "njev", "nlu"):
            setattr(traj, key, getattr(traj, key) + getattr(seg, key))
        traj.steps = list(traj.steps) + list(seg.steps)
        traj.jacobian, traj.t_last = seg.jacobian, seg.t_last
        if seg.status != "ok":
            traj.status, traj.message = seg.status, seg.message
            traj.interrupt_exit_code = seg.interrupt_exit_code
            if "simulate.max_steps" in seg.message:  # the segment saw only what was left
                traj.message = (f"stopped at t={seg.t_last:.17g}: reached simulate.max_steps"
                                f" = {options.max_steps}")
            break
        q_b, q_dot_b = np.array(seg.q[-1], dtype=float), np.array(seg.q_dot[-1], dtype=float)
        try:
            y = formulation.initial(tb, q_b, q_dot_b)
            if k + 1 < count:
                _write_checkpoint(checkpoint.path, input_sha256, k + 1, tb, q_b, q_dot_b,
                                  traj, wall_before + time.perf_counter() - started)
        except Interrupted as exc:
            # Between segments (mostly inside the checkpoint write, whose temporary is
            # removed; the previous checkpoint stays): the same partial result as a
            # signal inside a segment gives.
            PENDING_SIGNALS.clear()
            traj.status = "interrupted"
            traj.message = f"interrupted by {exc.signal_name} at t={tb:.17g}"
            traj.interrupt_exit_code = exc.exit_code
            break
    return traj


def _write_checkpoint(path: Path, input_sha256: str, segment: int, t: float, q, q_dot,
                      traj: Trajectory, wall_s: float) -> None:
    from cdyn.engine.io.hdf5 import set_attrs, write_atomic, write_dataset

    def fill(f):
        set_attrs(f, {"format": CHECKPOINT_FORMAT, "format_version": 1,
                      "input_sha256": input_sha256, "segment": segment, "t": t,
                      "wall_s": wall_s, "counters": {k: getattr(traj, k) for k in (
                          "n_steps", "n_restarts", "nfev", "njev", "nlu")},
                      "jacobian": traj.jacobian})
        write_dataset(f, "q", q)
        write_dataset(f, "q_dot", q_dot)
        write_dataset(f, "samples/t", np.asarray(traj.t, dtype=float))
        n = len(q)
        write_dataset(f, "samples/q", np.asarray(traj.q, dtype=float).reshape(-1, n))
        write_dataset(f, "samples/q_dot", np.asarray(traj.q_dot, dtype=float).reshape(-1, n))
        write_dataset(f, "steps", np.asarray(list(traj.steps), dtype=float).reshape(-1, 2))

    write_atomic(path, fill)


def _read_checkpoint(path: Path, input_sha256: str) -> dict | None:
    """The saved state of ``path`` (None when there is no checkpoint).

    Raises
    ------
    UsageError
        The checkpoint is unreadable or was written for another input.
    """
    from cdyn.engine.io.hdf5 import _text, open_result

    if not Path(path).exists():
        return None
    with open_result(path, CHECKPOINT_FORMAT, "--resume") as f:
        if _text(f.attrs["input_sha256"]) != input_sha256:
            raise UsageError(f"--resume: {path} was written for another input (spec, "
                             "--set, options or --checkpoint-every differ); remove it or "
                             "run without --resume")
        traj = Trajectory()
        counters = json.loads(_text(f.attrs["counters"]))
        for key, value in counters.items():
            setattr(traj, key, int(value))
        traj.jacobian = _text(f.attrs["jacobian"])
        traj.t = f["samples/t"][()].tolist()
        traj.q = list(f["samples/q"][()])
        traj.q_dot = list(f["samples/q_dot"][()])
        traj.steps = [tuple(row) for row in f["steps"][()].tolist()]
        return {"segment": int(f.attrs["segment"]), "traj": traj,
                "wall_s": float(f.attrs["wall_s"]), "q": f["q"][()], "q_dot": f["q_dot"][()]}


def _select_backend(spec: Spec, model: LambdifiedModel, options: SimulateOptions, method: str):
    """(CompiledBackend or None, note): `simulate.backend` resolved for this run.

    ``auto`` uses the compiled backend where it applies and a C compiler is present, else
    the Python one (the note says why); ``compiled`` refuses (exit 2) when it cannot run."""
    if options.backend == "python":
        return None, "python (requested)"
    reason = compiled.applicability(options.formulation, "DOP853" if method == "auto"
                                    else method)
    if reason is None:
        try:
            key = getattr(model, "library_key", None)  # a warm model knows its library
            backend = compiled.load(model, key, False) if key else None
            if backend is None:
                backend = compiled.build(model)
            return backend, f"compiled ({'cached' if backend.cache_hit else 'built'} " \
                            f"{backend.path.name})"
        except compiled.Unsupported as exc:
            reason = str(exc)
    if options.backend == "compiled":
        raise SpecError(spec.source, [Problem("simulate.backend", f"the compiled backend "
                                              f"cannot run this: {reason}",
                                              spec.lines.get("simulate.backend",
                                                             spec.lines.get("simulate")))])
    return None, f"python ({reason})"


class _SpoolView(Sequence):
    """Columns [start, stop) of a sample spool as a read-only sequence (what a
    Trajectory's t, q, q_dot lists are to their readers); ``scalar`` gives floats."""

    def __init__(self, spool, start: int, stop: int, scalar: bool = False):
        self.spool, self.start, self.stop, self.scalar = spool, start, stop, scalar

    def __len__(self) -> int:
        return len(self.spool)

    def __getitem__(self, k):
        if isinstance(k, slice):
            a, b, step = k.indices(len(self))
            rows = self.spool.read(a, b)[::step] if step > 0 else \
                np.asarray([self[i] for i in range(a, b, step)]).reshape(-1, self.spool.width)
        else:
            k = int(k) + (len(self) if int(k) < 0 else 0)
            if not 0 <= k < len(self):
                raise IndexError(k)
            rows = self.spool.read(k, k + 1)
        block = rows[:, self.start:self.stop]
        if self.scalar:
            block = block[:, 0]
        return block if isinstance(k, slice) else block[0]

    def __array__(self, dtype=None, copy=None):
        # block by block: only the selected columns are ever held whole
        out = np.empty((len(self), self.stop - self.start))
        for a in range(0, len(self), STREAM_BLOCK_ROWS):
            b = min(len(self), a + STREAM_BLOCK_ROWS)
            out[a:b] = self.spool.read(a, b)[:, self.start:self.stop]
        if self.scalar:
            out = out[:, 0]
        return out if dtype is None else out.astype(dtype)


def _attach_spool(traj: Trajectory, spool, n: int) -> None:
    """Point traj.t, q, q_dot at the spool, first moving in samples that a driver without
    a sink (the compiled one) returned as lists."""
    if len(traj.t):
        for a in range(0, len(traj.t), STREAM_BLOCK_ROWS):
            b = min(len(traj.t), a + STREAM_BLOCK_ROWS)
            spool.extend(np.column_stack([np.asarray(traj.t[a:b], dtype=float),
                                          np.asarray(traj.q[a:b], dtype=float).reshape(-1, n),
                                          np.asarray(traj.q_dot[a:b], dtype=float)
                                          .reshape(-1, n)]))
    traj.t = _SpoolView(spool, 0, 1, scalar=True)
    traj.q = _SpoolView(spool, 1, 1 + n)
    traj.q_dot = _SpoolView(spool, 1 + n, 1 + 2 * n)


def _post_process_streamed(spec, model: LambdifiedModel, dynamics: ConstrainedDynamics, traj,
                           residuals=None) -> dict:
    """:func:`_post_process` block by block, each dataset into its own ArraySpool.

    Every value is computed per sample as in the whole-run version, and the metrics are
    combined exactly (maxima of maxima; the invariant drift against the first sample), so
    the written data are bit-identical to an in-memory run's."""
    from cdyn.engine.io.hdf5 import ArraySpool

    N = len(traj.t)
    out: dict = {}
    metrics: dict = {}
    ref = None
    growth = _growth_fits(model, float(traj.t[0]), float(traj.t[N - 1])) if N else {}
    for a in range(0, N, STREAM_BLOCK_ROWS):
        b = min(N, a + STREAM_BLOCK_ROWS)
        part = Trajectory(t=traj.t[a:b], q=traj.q[a:b], q_dot=traj.q_dot[a:b])
        chunk = _post_process(spec, model, dynamics, part, residuals, growth)
        for key, value in chunk.pop("metrics").items():
            if key.startswith("max_abs_"):
                metrics[key] = max(metrics.get(key, value), value)
            elif key.startswith("final_abs_"):
                metrics[key] = value
        inv = chunk["invariants"]
        if ref is None:
            ref = inv[0].copy()
        for j, name in enumerate(model.invariant_names):
            key = f"max_rel_drift_{name}"
            value = float(np.max(np.abs(inv[:, j] - ref[j])) / max(abs(ref[j]), 1.0))
            metrics[key] = max(metrics.get(key, value), value)
        for key, arr in chunk.items():
            arr = np.asarray(arr, dtype=float)
            if arr.ndim == 2 and arr.shape[1] == 0:
                out[key] = np.empty((N, 0))  # nothing to store
                continue
            if key not in out:
                out[key] = ArraySpool(1 if arr.ndim == 1 else arr.shape[1], STREAM_BLOCK_ROWS)
            out[key].extend(arr)
    metrics.update(_growth_metrics(growth))
    out["metrics"] = metrics
    return out


def _post_process(spec, model: LambdifiedModel, dynamics: ConstrainedDynamics, traj,
                  residuals=None, growth: dict | None = None) -> dict:
    """Residuals, invariants, requested extras and drift metrics at the samples.

    ``residuals(t, q, q_dot, p) -> (phi, [phi_dot; psi], invariants)`` evaluates all
    samples at once (the compiled backend's); without it they are evaluated one by one.
    ``growth`` (name -> GrowthFit) is updated with this block's residuals and drifts when
    given (the streamed caller fits across blocks); else the growth exponents are fitted
    here and added to the metrics."""
    n, h = model.n, model.h
    p = dynamics.p
    N = len(traj.t)
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float).reshape(N, n)
    q_dot = np.asarray(traj.q_dot, dtype=float).reshape(N, n)
    phi = np.empty((N, h))
    vel = np.empty((N, model.m))
    inv = np.empty((N, len(model.invariant_names)))
    if residuals is not None and N:
        phi, vel, inv = residuals(t, q, q_dot, p)
    for i in range(N if residuals is None else 0):
        if h:
            phi[i] = model.phi(t[i], q[i], p)[0]
        if model.m:
            vel[i] = model.velocity_residual(t[i], q[i], q_dot[i], p)[0]
        if inv.shape[1]:
            inv[i] = model.invariants(t[i], q[i], q_dot[i], p)
    data = {"t": t, "q": q, "q_dot": q_dot, "holonomic": phi, "holonomic_rate": vel[:, :h],
            "nonholonomic": vel[:, h:], "invariants": inv}
    extras = set(spec.output.include)
    if "q_ddot" in extras:
        data["q_ddot"] = np.array([_safe(lambda i=i: dynamics.acceleration(
            t[i], q[i], q_dot[i]).q_ddot, n) for i in range(N)]).reshape(N, n)
    if {"constraint_force", "multipliers"} & extras:
        pairs = [_safe(lambda i=i: dynamics.multipliers(t[i], q[i], q_dot[i]), None)
                 for i in range(N)]
        lam = np.array([pr[0] if pr is not None else np.full(model.m, np.nan) for pr in pairs])
        qc = np.array([pr[1] if pr is not None else np.full(n, np.nan) for pr in pairs])
        if "multipliers" in extras:
            data["multipliers"] = lam.reshape(N, model.m)
        if "constraint_force" in extras:
            data["constraint_force"] = qc.reshape(N, n)
    if "q_recovered" in extras and h:
        data["q_recovered"] = _recover_positions(model, p, t, q)
    metrics = {}
    for key, arr in (("holonomic", phi), ("holonomic_rate", vel[:, :h]),
                     ("nonholonomic", vel[:, h:])):
        if arr.shape[1] and N:
            metrics[f"max_abs_{key}"] = float(np.max(np.abs(arr)))
            metrics[f"final_abs_{key}"] = float(np.max(np.abs(arr[-1])))
    for j, name in enumerate(model.invariant_names):
        if N:
            ref = inv[0, j]
            metrics[f"max_rel_drift_{name}"] = float(
                np.max(np.abs(inv[:, j] - ref)) / max(abs(ref), 1.0))
    if N:
        own = growth is None
        if own:
            growth = _growth_fits(model, t[0], t[-1])
        _update_growth(growth, model, t, phi, vel, inv)
        if own:
            metrics.update(_growth_metrics(growth))
    data["metrics"] = metrics
    return data


def _column_max_abs(q, q_dot, n: int) -> np.ndarray:
    """max |q_i|, max |q_dot_i| over the samples, shape (1, 2n); reads streamed
    (ArraySpool) data block by block."""
    out = np.zeros((1, 2 * n))
    for j, arr in enumerate((q, q_dot)):
        if isinstance(arr, (np.ndarray, list)):
            block = np.abs(np.asarray(arr, dtype=float).reshape(-1, n))
            out[0, j * n:(j + 1) * n] = np.nanmax(block, axis=0, initial=0.0)
            continue
        for a in range(0, len(arr), STREAM_BLOCK_ROWS):
            block = np.abs(arr.read(a, min(len(arr), a + STREAM_BLOCK_ROWS)).reshape(-1, n))
            out[0, j * n:(j + 1) * n] = np.maximum(out[0, j * n:(j + 1) * n],
                                                   np.nanmax(block, axis=0, initial=0.0))
    return out


def _growth_fits(model: LambdifiedModel, t0: float, t1: float) -> dict:
    """One GrowthFit per residual kind and invariant over the sampled span [t0, t1]."""
    from cdyn.engine.run.drift import GrowthFit

    h, u = model.h, model.u
    names = (["holonomic", "holonomic_rate"] if h else []) + (["nonholonomic"] if u else [])
    fits = {name: GrowthFit(t0, t1) for name in names}
    fits.update({f"drift_{name}": GrowthFit(t0, t1, from_first=True)
                 for name in model.invariant_names})
    return fits


def _update_growth(growth: dict, model: LambdifiedModel, t, phi, vel, inv) -> None:
    h = model.h
    blocks = {"holonomic": phi, "holonomic_rate": vel[:, :h], "nonholonomic": vel[:, h:]}
    blocks.update({f"drift_{name}": inv[:, j] for j, name in enumerate(model.invariant_names)})
    for name, fit in growth.items():
        fit.update(t, blocks[name])


def _growth_metrics(growth: dict) -> dict:
    """growth_exponent_<name>: k of running max |v| ~ (t - t0)^k (engine/drift.py)."""
    out = {}
    for name, fit in growth.items():
        k = fit.exponent()
        if k is not None:
            out[f"growth_exponent_{name}"] = k
    return out


def _safe(fn, n):
    try:
        return fn()
    except DynamicsError:
        return np.full(n, np.nan) if n is not None else None


def _recover_positions(model: LambdifiedModel, p, t, q) -> np.ndarray:
    """The paper's Fig. 2d: dependent positions recomputed from phi = 0 with the independent
    ones held. The dependent set is chosen from phi_q by column pivoting at the first sample
    and kept, unless it degrades (sigma_min(phi_q[:, D]) < REPARTITION_RATIO |phi_q|)."""
    from cdyn.engine.formulations.constraint_velocity import REPARTITION_RATIO, choose_dependent

    out = q.copy()
    dep = None
    for i in range(len(t)):
        _, J = model.phi(t[i], q[i], p)
        if dep is None or np.linalg.svd(J[:, dep], compute_uv=False).min() < \
                REPARTITION_RATIO * np.linalg.norm(J, 2):
            dep = choose_dependent(J)
        if not len(dep):
            continue
        free = np.zeros(model.n, dtype=bool)
        free[dep] = True

        def residual(x, i=i, dep=dep):
            full = q[i].copy()
            full[dep] = x
            F, Jf = model.phi(t[i], full, p)
            return F, Jf[:, dep]

        x, _ = project(residual, q[i][dep])
        out[i, dep] = x
    return out


def _versions() -> dict:
    """The versions of the stack (engine/versions.py: a warm run imports neither scipy
    nor sympy)."""
    import h5py

    from cdyn.engine.io.versions import installed_version

    return {"numpy_version": np.__version__, "scipy_version": installed_version("scipy"),
            "sympy_version": installed_version("sympy"), "h5py_version": h5py.__version__,
            "python_version": platform.python_version()}


def _write(path, spec: Spec, model, state, traj, data, metrics, solver_info, notes,
           provenance: dict | None = None) -> None:
    from cdyn.engine.io.hdf5 import (
        ArraySpool,
        data_digest,
        set_attrs,
        write_atomic,
        write_dataset,
        write_dataset_chunked,
    )

    names = list(spec.coordinates)
    vnames = [c + "_dot" for c in names]
    h_labels, v_labels = constraint_labels(model.h, model.u)

    def put(group, name, key, labels=None, column=None):
        """data[key] (or its column) as dataset ``name``: in memory, or block by block
        from a spool (streamed runs)."""
        src = data[key]
        if not isinstance(src, ArraySpool):
            write_dataset(group, name, src if column is None else src[:, column], labels)
            return
        if key == "t":
            column = 0
        read = src.read if column is None else (lambda a, b: src.read(a, b)[:, column])
        write_dataset_chunked(group, name, len(src), src.width if column is None else None,
                              read, labels)

    def fill(f):
        set_attrs(f, {
            "format": FORMAT, "format_version": FORMAT_VERSION, "status": traj.status,
            "message": traj.message, "cdyn_version": __version__, "spec_name": spec.name,
            "spec_sha256": hashlib.sha256(spec.text.encode()).hexdigest(),
            "spec_text": spec.text, "spec_source": spec.source,
            "parameters": json.dumps({k: float(v) for k, v in spec.parameter_values.items()},
                                     sort_keys=True),
            **_versions(), **(provenance or {}),
        })
        put(f, "t", "t")
        put(f, "q", "q", names)
        put(f, "q_dot", "q_dot", vnames)
        res = f.create_group("residuals")
        h = model.h
        if h:
            put(res, "holonomic", "holonomic", h_labels)
            put(res, "holonomic_rate", "holonomic_rate", v_labels[:h])
        if model.u:
            put(res, "nonholonomic", "nonholonomic", v_labels[h:])
        inv = f.create_group("invariants")
        for j, name in enumerate(model.invariant_names):
            put(inv, name, "invariants", column=j)
        for extra in ("q_ddot", "constraint_force", "q_recovered"):
            if extra in data:
                put(f, extra, extra, names)
        if "multipliers" in data:
            put(f, "multipliers", "multipliers", h_labels + v_labels[h:])
        set_attrs(f.create_group("metrics"), metrics)
        set_attrs(f.create_group("solver"), solver_info)
        g = f.create_group("initial")
        write_dataset(g, "q_given", state.q_given, names)
        write_dataset(g, "q_dot_given", state.q_dot_given, vnames)
        write_dataset(g, "q0", state.q0, names)
        write_dataset(g, "q_dot0", state.q_dot0, vnames)
        set_attrs(g, {"position_correction_norm": state.position_correction,
                      "velocity_correction_norm": state.velocity_correction,
                      "consistency": spec.initial.consistency,
                      "solved": "; ".join(state.solved), "notes": "; ".join(notes)})
        # Over the datasets only (no timings): equal for bit-identical reruns.
        f.attrs["data_sha256"] = data_digest(f)

    write_atomic(path, fill, check=raise_pending_signal)


__all__ = ["run", "RunRequest", "RunResult", "METHODS"]
