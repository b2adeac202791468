"""`cdyn run`: consistent initial data, integration of Eq. (5), drift metrics, HDF5 result.

:func:`simulate` computes a run (nothing written): it resolves the options, selects the
backend (:func:`~cdyn.engine.run.backends.select_backend`), sets up the formulation on it,
integrates (segment by segment with a checkpoint; streamed through disk for many samples)
and post-processes. :func:`run` adds the write of the result file and the answer to
SIGINT/SIGTERM outside the integration.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import platform
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine.errors import EXIT_NUMERICAL, EXIT_OK, EXIT_SIGINT, Problem, SpecError, UsageError
from cdyn.engine.formulations import FORMULATIONS, Formulation
from cdyn.engine.formulations.choice import choose_formulation
from cdyn.engine.integrate.audits import stiffness_check, tolerance_note
from cdyn.engine.integrate.events import EventFunctions, event_functions
from cdyn.engine.integrate.methods import IMPLICIT, choose_method
from cdyn.engine.integrate.trajectory import Trajectory, output_times
from cdyn.engine.interrupts import Interrupted, clear_pending, raising
from cdyn.engine.io.hdf5 import ArraySpool, preload
from cdyn.engine.io.output_guard import refuse_folder_as_output, refuse_input_as_output
from cdyn.engine.io.versions import platform_text
from cdyn.engine.numeric.dynamics import ConstrainedDynamics, DynamicsError, RankCalibration
from cdyn.engine.numeric.initial import consistent_initial_state
from cdyn.engine.run import sensitivity
from cdyn.engine.run import stream as streaming
from cdyn.engine.run.backends import Backend, make_backend, select_backend
from cdyn.engine.run.checkpoint import (
    Checkpoint,
    checkpoint_path,
    integrate_segments,
    is_checkpoint,
    refuse_foreign_checkpoint_file,
)
from cdyn.engine.run.postprocess import post_process, residual_check
from cdyn.engine.run.progress_line import ProgressLine
from cdyn.engine.run.request import RunRequest, RunResult, input_digest, resolve_options
from cdyn.engine.run.result_file import write_result
from cdyn.engine.run.warm_contract import warm_info
from cdyn.engine.spec.event_kinds import ACTIONS, EVENT_KINDS
from cdyn.engine.spec.options import SimulateOptions

if TYPE_CHECKING:  # sympy: imported where a model is derived (a warm run derives none)
    from cdyn.engine.numeric.initial import InitialState
    from cdyn.engine.numeric.interface import NumericModel
    from cdyn.engine.spec.document import Spec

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
        spools = [v for v in self.data.values() if isinstance(v, ArraySpool)]
        if isinstance(self.traj.t, streaming.SpoolView):
            spools.append(self.traj.t.spool)
        for spool in spools:
            spool.close()

    @property
    def exit_code(self) -> int:
        return {"ok": EXIT_OK, "failed": EXIT_NUMERICAL}.get(
            self.traj.status, self.traj.interrupt_exit_code or EXIT_SIGINT)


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
        simulated time (see :class:`~cdyn.engine.run.checkpoint.Checkpoint`).
    resume : bool
        Continue from the checkpoint of ``output`` when there is one for the same input
        (else start from t_start; the notes say which). Needs ``checkpoint_every``.
    command_line : list of str, optional
        Recorded in the result (default ``sys.argv``).
    model, state : optional
        As :func:`simulate` (a warm run passes both, see cdyn.engine.run.warm).
    on_simulation : callable, optional
        Called with the finished :class:`Simulation` before the write (the warm-run
        cache keeps what a warm run of the same input needs).

    Raises
    ------
    SpecError, UsageError
        Bad options, inconsistent/impossible initial data, a checkpoint of another input,
        an unwritable output (nothing is written; an earlier result is kept).
    Interrupted
        SIGINT/SIGTERM before the integration or during the write (nothing written); its
        ``stage`` says which.
    """
    output = Path(output) if output is not None else Path("outputs") / f"{spec.name}.h5"
    checkpoint = _checkpoint(output, checkpoint_every, resume)
    # Before any work: the result (and the checkpoint) must not overwrite the spec, and a
    # checkpoint name may only hold a checkpoint (an earlier result there would be
    # overwritten and then deleted).
    refuse_folder_as_output(output, "-o")
    refuse_input_as_output(output, [spec.source], "-o")
    if checkpoint is not None:
        refuse_input_as_output(checkpoint.path, [spec.source], "--checkpoint-every")
        refuse_foreign_checkpoint_file(checkpoint.path)
    # Signals outside the integration (derivation, write) abort cleanly: the write's
    # temporary is removed and an earlier result stays (Python's default SIGTERM would
    # leave the temporary behind and skip every `finally`).
    stage = "setup or post-processing"
    preload()  # h5py now, not after a signal: the stop latency excludes its import
    clear_pending()
    with raising():
        try:
            sim = simulate(spec, request, progress, model=model, checkpoint=checkpoint,
                           stream=True, state=state)
            if on_simulation is not None:
                on_simulation(sim)
            traj = sim.traj
            summary = _summary(sim, output)
            stage = "the write"
            try:
                write_result(output, spec, sim.model, sim.state, traj, sim.data, sim.metrics,
                             sim.solver_info, sim.notes,
                             _provenance(sim, request, command_line, checkpoint))
            finally:
                sim.close()
        except Interrupted as exc:
            clear_pending()
            raise exc.at(stage) from None
    if checkpoint is not None and traj.status == "ok" and is_checkpoint(checkpoint.path):
        # The result holds everything the checkpoint did: a later --resume starts afresh.
        # Only a checkpoint is removed (whatever else appeared at its name meanwhile stays).
        with contextlib.suppress(OSError):
            checkpoint.path.unlink()
    return RunResult(traj.status, traj.message, sim.exit_code, output, summary, traj.limit,
                     traj.cause)


def _checkpoint(output: Path, every: float | None, resume: bool) -> Checkpoint | None:
    """The checkpoint of ``--checkpoint-every`` / ``--resume`` (None without)."""
    if every is None:
        if resume:
            raise UsageError("--resume needs --checkpoint-every (the same value as the run "
                             "that wrote the checkpoint)")
        return None
    if not (every > 0 and math.isfinite(every)):
        raise UsageError(f"--checkpoint-every: must be a positive number, got {every:g}")
    return Checkpoint(float(every), checkpoint_path(output), resume)


def _summary(sim: Simulation, output: Path) -> dict:
    """The run's summary (what `cdyn run --json` and a sweep's rows read)."""
    traj = sim.traj
    return {
        "spec": sim.spec.name, "status": traj.status, "message": traj.message,
        "output": str(output), "n_samples": len(traj.t), "metrics": sim.metrics,
        "solver": sim.solver_info,
        "initial": {"solved": sim.state.solved, "notes": sim.notes,
                    "moved": [list(m) for m in sim.state.moved],
                    "warnings": [w.as_dict() for w in sim.state.warnings]},
        "mass": mass_origin(sim.spec),
        "input_sha256": sim.inputs.get("input_sha256", ""),
        "warnings": run_warnings(sim),
        **({"events": events_summary(sim.traj.events, bool(sim.spec.unilateral))}
           if sim.spec.events or sim.spec.unilateral else {}),
    }


def events_summary(events: list, unilateral: bool = False) -> dict:
    """The summary's ``events`` (only for a spec with events or unilateral rows):
    ``count``, ``by_kind`` (``record``, ``stop``, and with unilateral rows ``impact``,
    ``contact``, ``release``: how many of each), ``first`` and ``last`` (``t``, ``name``,
    ``kind``; None without events)."""
    def brief(e):
        return {"t": float(e.t), "name": e.name, "kind": e.kind} if e is not None else None

    return {"count": len(events),
            "by_kind": {kind: sum(e.kind == kind for e in events) for kind in (
                EVENT_KINDS if unilateral else ACTIONS)},
            "first": brief(events[0] if events else None),
            "last": brief(events[-1] if events else None)}


def mass_origin(spec: Spec) -> dict:
    """How M was given: ``kind`` (identity, diagonal, full, kinetic_energy) and whether
    it is the default identity of a spec without ``mass`` (``defaulted``)."""
    return {"kind": spec.mass_kind, "defaulted": bool(spec.mass_defaulted)}


def run_warnings(sim: Simulation) -> list[dict]:
    """Every warning of a run, structured (``kind``, ``field``, ``message``): the spec's
    (kind "spec", the complete line), each given initial value that was moved
    (:class:`~cdyn.engine.numeric.initial.InitialWarning`, with its ``size``) and the
    constraint residuals beyond their tolerance (kind "residual")."""
    out = [{"kind": "spec", "field": "", "message": line} for line in sim.spec.warnings]
    out += [w.as_dict() for w in sim.state.warnings]
    for kind in ("residual", "sensitivity"):
        if sim.solver_info.get(f"{kind}_warning"):
            out.append({"kind": kind, "field": "",
                        "message": sim.solver_info[f"{kind}_warning"]})
    return out


def _provenance(sim: Simulation, request: RunRequest | None,
                command_line: list[str] | None, checkpoint: Checkpoint | None) -> dict:
    """The result's provenance attributes (inputs, command line, platform, checkpoint)."""
    return {
        **sim.inputs,
        "warnings": json.dumps(run_warnings(sim)),
        "mass": json.dumps(mass_origin(sim.spec)),
        "overrides": json.dumps((request.overrides if request else None) or {},
                                sort_keys=True),
        "command_line": shlex.join(sys.argv if command_line is None else command_line),
        "platform": platform_text(), "machine": platform.machine(),
        "checkpoint_every": checkpoint.every if checkpoint else 0.0,
        "resumed_from": (checkpoint.resumed_from if checkpoint and
                         checkpoint.resumed_from is not None else math.nan),
    }


@dataclass
class _Setup:
    """A run set up on its backend, ready to integrate."""

    backend: Backend
    state: InitialState
    dynamics: ConstrainedDynamics
    formulation: Formulation
    calibration: RankCalibration
    y0: np.ndarray
    method: str
    method_note: str


def simulate(spec: Spec, request: RunRequest | None = None, progress: bool = False,
             model: NumericModel | None = None, checkpoint: Checkpoint | None = None,
             stream: bool = False, state: InitialState | None = None,
             audits: bool = True) -> Simulation:
    """Initial data, integration and post-processing of one run (nothing written).

    Parameters
    ----------
    model : NumericModel, optional
        A model derived earlier for the same spec (reused by batch tools; a warm run's);
        its setup time is then not counted again.
    checkpoint : Checkpoint, optional
        Integrate segment by segment, writing (and on resume reading) its file.
    stream : bool
        Above STREAM_MIN_SAMPLES output times, keep the samples and the post-processed
        datasets on disk (``data`` then holds ArraySpool objects, which :func:`run`'s
        writer reads block by block) instead of in memory. Not with a checkpoint or
        ``q_recovered`` (whose dependent set is chosen over the whole run).
    state : InitialState, optional
        The consistent initial state, when already known for this spec and model (a warm
        run: computed in an earlier process with the compiled library's functions; a run
        on the Python backend solves it again).
    audits : bool
        False leaves out the stiffness audit and the tolerance note, which only the
        result file's notes and ``solver`` attributes carry (``stiffness_indicator`` is
        then None, ``stiff_bound`` False): a summary-only or store sweep, whose rows keep
        neither, runs thousands of tasks and skips their cost. Everything else (the
        trajectory, the post-processing, the metrics) is the same.
    """
    options = resolve_options(spec, request or RunRequest())
    started = time.perf_counter()
    if model is None:
        from cdyn.engine.numeric.derive import derived_model

        # forward sensitivities differentiate the expanded symbolic system (a templated
        # family's model evaluates its templates and has none)
        model = derived_model(spec, templated=not options.sensitivities)
    options, formulation_reason = _choose_formulation(options, model, spec)
    decision = select_backend(spec, model, options)
    if decision.library is None:
        # A given state was computed with the compiled library's constraint functions
        # (the warm-run cache keeps only those); on Python a cold run solves it with the
        # lambdified ones, which may round differently: solve it again, the same way.
        state = None
    inputs = input_digest(spec, options, checkpoint)
    setup = _set_up(spec, options, make_backend(decision, model, options), state)
    if options.sensitivities:  # integrated beside the state (cdyn.engine.run.sensitivity)
        setup = sensitivity.augment(spec, options, setup, checkpoint, request)
    # the event functions are generated in the setup (None without `events`)
    events = event_functions(spec, setup.backend.model.parameter_names, setup.dynamics.p,
                             (options.t_start, setup.state.q0))
    setup_s = time.perf_counter() - started
    integrate_started = time.perf_counter()
    traj, checkpoint_note = _integrate(spec, options, setup, progress, checkpoint, stream,
                                       inputs["input_sha256"], events)
    integrate_s = time.perf_counter() - integrate_started
    backend, dynamics = setup.backend, setup.dynamics
    # E where W = 0: at the consistent initial state (the first sample may come later)
    energy0 = backend.model.energy(options.t_start, setup.state.q0, setup.state.q_dot0,
                                   dynamics.p)[0] if backend.model.has_energy else None
    if isinstance(traj.t, streaming.SpoolView):
        data = streaming.post_process_streamed(spec, backend.model, dynamics, traj,
                                               backend.residuals(), energy0)
    else:
        data = post_process(spec, backend.model, dynamics, traj, backend.residuals(),
                            energy0=energy0)
    sensitivity.finish(setup.formulation, traj, data)
    if audits:
        notes, stiffness, stiff_bound = _notes(spec, options, setup, traj, data,
                                               checkpoint_note)
    else:  # nothing will read them (see the docstring)
        notes, stiffness, stiff_bound = list(setup.state.notes), None, False
    residual_metrics, residual_warning = residual_check(
        backend.model, dynamics.p, data, options.rtol, options.atol, options.formulation)
    data["metrics"].update(residual_metrics)
    if residual_warning:
        notes.append(residual_warning)
    solver_info = {
        "method": setup.method, "method_requested": options.method,
        "formulation": options.formulation,
        "formulation_requested": requested_formulation(spec, request),
        "formulation_reason": formulation_reason,
        "formulation_description": setup.formulation.description,
        "drift_control": "none" if options.formulation == "standard" else options.formulation,
        "rtol": options.rtol, "atol": options.atol,
        "atol_coordinates": dict(options.atol_coordinates), "nfev": traj.nfev,
        "n_rhs_evaluations": dynamics.n_evaluations, "njev": traj.njev, "nlu": traj.nlu,
        "n_steps": traj.n_steps, "n_restarts": traj.n_restarts,
        "t_start": options.t_start, "t_end": options.t_end, "t_reached": traj.t_last,
        "setup_s": setup_s, "integrate_s": integrate_s,
        # integrate_s = the method's own work + the fixed cost around it (driver, sample
        # storage, the compiled run's Python audits): the work-precision study times both
        "stepping_s": traj.stepping_s, "integrate_overhead_s": integrate_s - traj.stepping_s,
        "total_s": time.perf_counter() - started, "max_steps": options.max_steps,
        "max_wall_time": options.max_wall_time, "rank_A_initial": setup.calibration.rank,
        "m": model.m, "jacobian": traj.jacobian, "stiff_bound": stiff_bound,
        "constraint_solve": traj.constraint_solve, "newton_solve": traj.newton_solve,
        **backend.info(),
        "stiffness_indicator": stiffness,
        **setup.formulation.info(),
        "residual_warning": residual_warning,
        **({"sensitivity_warning": sensitivity.nonsmooth_warning(setup.formulation)}
           if options.sensitivities else {}),
        # what a warm run read outside its contract (all of it is read by now but the
        # write's spec and model fields, which are the contract's)
        **warm_info(model),
    }
    metrics = data.pop("metrics")
    return Simulation(spec, setup.state, traj, data, metrics, solver_info, notes, inputs,
                      model, backend.library_key)


def _choose_formulation(options: SimulateOptions, model: NumericModel, spec=None
                        ) -> tuple[SimulateOptions, str]:
    """`simulate.formulation: auto` resolved for this model (see
    :mod:`cdyn.engine.formulations.choice`; unilateral rows count as constraints):
    (options, the reason, "" when explicit)."""
    k = len(spec.unilateral)
    name, reason = choose_formulation(options.formulation, options.method, model.h, model.m,
                                      k, spec.lines.get("simulate.formulation"), spec.source)
    if name != options.formulation:
        options = dataclasses.replace(options, formulation=name)
    return options, reason


def requested_formulation(spec: Spec, request: RunRequest | None) -> str:
    """`simulate.formulation` as asked (``--formulation``, else the spec's)."""
    if request is not None and request.formulation is not None:
        return request.formulation
    return spec.simulate.formulation


def _set_up(spec: Spec, options: SimulateOptions, backend: Backend,
            state: InitialState | None) -> _Setup:
    """The consistent initial state, the formulation on ``backend``, its rank calibration,
    y0 and the method (``auto`` resolved). A compiled backend that cannot run what this
    start needs (the method ``auto`` chose; a rank-deficient start) hands the run to the
    Python backend, from the same initial state and method.

    Raises
    ------
    SpecError
        Inconsistent initial data, or Eq. (5) cannot be evaluated at the start.
    """
    if state is None:
        state = consistent_initial_state(backend.model)  # may raise SpecError: nothing written
    try:
        setup = _formulate(options, backend, state, options.method, "")
        reason = backend.unsupported(setup.method, setup.calibration)
        if reason:
            python = make_backend(backend.decision.to_python(reason), backend.base, options)
            setup = _formulate(options, python, state, setup.method, setup.method_note)
        if setup.method in IMPLICIT and setup.formulation.has_jacobian:
            setup.dynamics.prepare_jacobian()  # setup time, not integration time
    except DynamicsError as exc:
        raise SpecError(spec.source, [Problem("initial", f"cannot start: {exc}",
                                              spec.lines.get("initial"))]) from None
    return setup


def _formulate(options: SimulateOptions, backend: Backend, state: InitialState, method: str,
               method_note: str) -> _Setup:
    """The formulation on ``backend`` at the initial state (``method`` "auto" resolved)."""
    dynamics = backend.dynamics()
    formulation = FORMULATIONS[options.formulation](dynamics, options)
    backend.prepare()
    t0 = options.t_start
    calibration = dynamics.calibrate_rank(t0, state.q0, state.q_dot0)
    formulation.scale_work(t0, state.q0, state.q_dot0, options.rtol, options.atol)
    y0 = formulation.initial(t0, state.q0, state.q_dot0)
    if method == "auto":
        method, method_note = choose_method(backend.rhs(formulation), t0, y0, options.t_end)
    return _Setup(backend, state, dynamics, formulation, calibration, y0, method, method_note)


def _integrate(spec: Spec, options: SimulateOptions, setup: _Setup, progress: bool,
               checkpoint: Checkpoint | None, stream: bool, input_sha256: str,
               events: EventFunctions | None = None) -> tuple[Trajectory, str]:
    """The integration of a set-up run (locating ``events`` when given): (Trajectory, the
    checkpoint note or '')."""
    backend, formulation, method = setup.backend, setup.formulation, setup.method
    t0, t1 = options.t_start, options.t_end
    times = output_times(t0, t1, spec.output.samples, spec.output.every, spec.output.times)
    display = ProgressLine(t0, t1, progress)
    samples = streaming.SampleStream(backend.model.n, formulation.nw) if stream and \
        not options.sensitivities and streaming.should_stream(
            len(times), checkpoint is not None, spec.output.include) else None

    def integrate(ta, ya, tb, sample_times, max_steps, max_wall_time):
        return backend.integrate(formulation, method, ta, ya, tb, sample_times,
                                 max_steps=max_steps, max_wall_time=max_wall_time,
                                 progress=display, stream=samples, events=events)

    with raising():
        try:
            if checkpoint is None:
                traj = integrate(t0, setup.y0, t1, times, options.max_steps,
                                 options.max_wall_time)
            else:
                traj = integrate_segments(integrate, formulation, t0, setup.y0, t1, times,
                                          options, checkpoint, input_sha256)
        finally:
            display.close()
    if samples is not None:
        streaming.attach_spool(traj, samples.spool, backend.model.n)
    note = ""
    if checkpoint is not None:
        note = (f"checkpointed every {checkpoint.every:g} (integrator restarted at each "
                "boundary)" + (f"; resumed from t={checkpoint.resumed_from:.17g}"
                               if checkpoint.resumed_from is not None else ""))
    return traj, note


def _notes(spec: Spec, options: SimulateOptions, setup: _Setup, traj: Trajectory, data: dict,
           checkpoint_note: str) -> tuple[list[str], float | None, bool]:
    """The result's notes, the stiffness indicator and whether the run is stiff-bound."""
    notes = list(setup.state.notes)
    if checkpoint_note:
        notes.append(checkpoint_note)
    rhs, fd_jacobian = setup.backend.stiffness_functions(setup.formulation)
    stiffness, stiff_bound, stiff_note = stiffness_check(
        setup.formulation, setup.method, traj, rhs=rhs, fd_jacobian_of_rhs=fd_jacobian)
    if stiff_note:
        notes.append(stiff_note)
    if setup.calibration.note:
        notes.append(setup.calibration.note)
    if len(traj.t):
        n = setup.backend.model.n
        names = list(spec.coordinates) + [c + "_dot" for c in spec.coordinates]
        note = tolerance_note(names, streaming.column_max_abs(data["q"], data["q_dot"], n),
                              options.rtol, options.atol)
        if note:
            notes.append(note)
    if setup.method_note:
        notes.append(setup.method_note)
    return notes, stiffness, stiff_bound


__all__ = ["run", "simulate", "Simulation", "RunRequest", "RunResult", "resolve_options",
           "checkpoint_path"]
