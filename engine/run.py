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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, compiled
from .dynamics import ConstrainedDynamics, DynamicsError
from .errors import CdynError, Problem, SpecError, UsageError
from .formulations import FORMULATIONS
from .initial import consistent_initial_state, constraint_labels, project
from .integrate import (
    METHODS,
    Interrupted,
    Trajectory,
    choose_method,
    integrate,
    output_times,
    stiffness_check,
)
from .model import ConstrainedSystem
from .numeric import CompiledModel
from .spec import BACKEND_NAMES, METHOD_NAMES, SimulateOptions, Spec

FORMAT = "cdyn.run"
FORMAT_VERSION = 1
CHECKPOINT_FORMAT = "cdyn.checkpoint"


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
        for sig, name, code in ((signal.SIGTERM, "SIGTERM", 143), (signal.SIGINT, "SIGINT", 130)):
            try:
                self.previous[sig] = signal.signal(sig, self._handler(name, code))
            except ValueError:  # not in the main thread
                pass
        return self

    @staticmethod
    def _handler(name, code):
        def handler(signum, frame):
            raise Interrupted(name, code)
        return handler

    def __exit__(self, *exc):
        for sig, prev in self.previous.items():
            signal.signal(sig, prev)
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
        command_line: list[str] | None = None) -> RunResult:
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
    with _SignalGuard():
        try:
            sim = simulate(spec, request, progress, checkpoint=checkpoint)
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
            _write(output, spec, sim.state, traj, sim.data, sim.metrics, sim.solver_info,
                   sim.notes, provenance)
        except Interrupted as exc:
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
    simulate options (command-line overrides applied), the output options and the
    checkpoint interval (restarts change the data) form a canonical JSON document; its
    SHA-256 is ``input_sha256``.
    """
    doc = {
        "spec_text": spec.text,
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
             model: CompiledModel | None = None, checkpoint: Checkpoint | None = None
             ) -> Simulation:
    """Initial data, integration and post-processing of one run (nothing written).

    Parameters
    ----------
    model : CompiledModel, optional
        A model compiled earlier for the same spec (reused by batch tools); its setup
        time is then not counted again.
    checkpoint : Checkpoint, optional
        Integrate segment by segment, writing (and on resume reading) its file.
    """
    options = resolve_options(spec, request or RunRequest())
    started = time.perf_counter()
    if model is None:
        model = CompiledModel(ConstrainedSystem(spec))
    backend, backend_note = _select_backend(spec, model, options, options.method)
    if backend is None:
        return _simulate(spec, options, model, None, backend_note, progress, started,
                         checkpoint)
    backend.install(model)
    try:
        return _simulate(spec, options, model, backend, backend_note, progress, started,
                         checkpoint)
    finally:
        backend.uninstall(model)  # a model reused by a later Python run stays pure


def _simulate(spec, options, model, backend, backend_note, progress, started,
              checkpoint=None) -> Simulation:
    p = model.p
    inputs = input_digest(spec, options, checkpoint)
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
        rank0 = dynamics.rank(t0, state.q0, state.q_dot0)
        y0 = formulation.initial(t0, state.q0, state.q_dot0)
        method, method_note = options.method, ""
        if method == "auto":
            method, method_note = choose_method(rhs, t0, y0, t1)
            if backend is not None and compiled.applicability(options.formulation, method):
                backend_note = f"python ({compiled.applicability(options.formulation, method)})"
                backend.uninstall(model)
                backend, rhs = None, formulation.rhs
                dynamics.evaluate_terms = None
                model.dynamics  # noqa: B018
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
            tr = compiled.integrate(
                backend, p, options.formulation, ta, ya, tb, sample_times, rtol=options.rtol,
                atol=options.atol, max_steps=max_steps,
                max_wall_time=max_wall_time, alpha=options.baumgarte_alpha,
                beta=options.baumgarte_beta, progress=display, method=method,
                partition=formulation)
            dynamics.n_evaluations += tr.nfev
            return tr
        return integrate(formulation, method, ta, ya, tb, sample_times, rtol=options.rtol,
                         atol=options.atol, max_steps=max_steps,
                         max_wall_time=max_wall_time, progress=display)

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
    checkpoint_note = ""
    if checkpoint is not None:
        checkpoint_note = (
            f"checkpointed every {checkpoint.every:g} (integrator restarted at each boundary)"
            + (f"; resumed from t={checkpoint.resumed_from:.17g}"
               if checkpoint.resumed_from is not None else ""))

    data = _post_process(spec, model, dynamics, traj,
                         backend.residuals if backend is not None else None)
    notes = list(state.notes)
    if checkpoint_note:
        notes.append(checkpoint_note)
    stiffness, stiff_bound, stiff_note = stiffness_check(
        formulation, method, traj, rhs=rhs if backend is not None else None)
    if stiff_note:
        notes.append(stiff_note)
    if model.m and rank0 < model.m:
        notes.append(f"rank A = {rank0} < m = {model.m} at the initial state: redundant "
                     "constraints (handled by the Moore-Penrose inverse)")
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
    return Simulation(spec, state, traj, data, metrics, solver_info, notes, inputs)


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
            traj.status = "interrupted"
            traj.message = f"interrupted by {exc.signal_name} at t={tb:.17g}"
            traj.interrupt_exit_code = exc.exit_code
            break
    return traj


def _write_checkpoint(path: Path, input_sha256: str, segment: int, t: float, q, q_dot,
                      traj: Trajectory, wall_s: float) -> None:
    from .results import set_attrs, write_atomic, write_dataset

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
    from .results import _text, open_result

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


def _select_backend(spec: Spec, model: CompiledModel, options: SimulateOptions, method: str):
    """(CompiledBackend or None, note): `simulate.backend` resolved for this run.

    ``auto`` uses the compiled backend where it applies and a C compiler is present, else
    the Python one (the note says why); ``compiled`` refuses (exit 2) when it cannot run."""
    if options.backend == "python":
        return None, "python (requested)"
    reason = compiled.applicability(options.formulation, "DOP853" if method == "auto"
                                    else method)
    if reason is None:
        try:
            backend = compiled.build(model, jacobian=compiled.wants_jacobian(
                options.formulation, method))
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


def _post_process(spec, model: CompiledModel, dynamics: ConstrainedDynamics, traj,
                  residuals=None) -> dict:
    """Residuals, invariants, requested extras and drift metrics at the samples.

    ``residuals(t, q, q_dot, p) -> (phi, [phi_dot; psi], invariants)`` evaluates all
    samples at once (the compiled backend's); without it they are evaluated one by one."""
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
    data["metrics"] = metrics
    return data


def _safe(fn, n):
    try:
        return fn()
    except DynamicsError:
        return np.full(n, np.nan) if n is not None else None


def _recover_positions(model: CompiledModel, p, t, q) -> np.ndarray:
    """The paper's Fig. 2d: dependent positions recomputed from phi = 0 with the independent
    ones held. The dependent set is chosen from phi_q by column pivoting at the first sample
    and kept, unless it degrades (sigma_min(phi_q[:, D]) < REPARTITION_RATIO |phi_q|)."""
    from .formulations.constraint_velocity import REPARTITION_RATIO, choose_dependent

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
    import h5py
    import scipy
    import sympy

    return {"numpy_version": np.__version__, "scipy_version": scipy.__version__,
            "sympy_version": sympy.__version__, "h5py_version": h5py.__version__,
            "python_version": platform.python_version()}


def _write(path, spec: Spec, state, traj, data, metrics, solver_info, notes,
           provenance: dict | None = None) -> None:
    from .results import data_digest, set_attrs, write_atomic, write_dataset

    names = list(spec.coordinates)
    vnames = [c + "_dot" for c in names]
    h_labels, v_labels = constraint_labels(len(spec.holonomic), len(spec.nonholonomic))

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
        write_dataset(f, "t", data["t"])
        write_dataset(f, "q", data["q"], names)
        write_dataset(f, "q_dot", data["q_dot"], vnames)
        res = f.create_group("residuals")
        h = len(spec.holonomic)
        if h:
            write_dataset(res, "holonomic", data["holonomic"], h_labels)
            write_dataset(res, "holonomic_rate", data["holonomic_rate"], v_labels[:h])
        if spec.nonholonomic:
            write_dataset(res, "nonholonomic", data["nonholonomic"], v_labels[h:])
        inv = f.create_group("invariants")
        for j, name in enumerate(spec.invariants):
            write_dataset(inv, name, data["invariants"][:, j])
        for extra in ("q_ddot", "constraint_force", "q_recovered"):
            if extra in data:
                write_dataset(f, extra, data[extra], names)
        if "multipliers" in data:
            write_dataset(f, "multipliers", data["multipliers"], h_labels + v_labels[h:])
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

    write_atomic(path, fill)


__all__ = ["run", "RunRequest", "RunResult", "METHODS"]
