"""`cdyn run`: consistent initial data, integration of Eq. (5), drift metrics, HDF5 result."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, compiled
from .dynamics import ConstrainedDynamics, DynamicsError
from .errors import Problem, SpecError
from .formulations import FORMULATIONS
from .initial import consistent_initial_state, constraint_labels, project
from .integrate import METHODS, Interrupted, choose_method, integrate, output_times, stiffness_check
from .model import ConstrainedSystem
from .numeric import CompiledModel
from .spec import BACKEND_NAMES, METHOD_NAMES, SimulateOptions, Spec

FORMAT = "cdyn.run"
FORMAT_VERSION = 1


@dataclass
class RunRequest:
    """Command-line overrides of the spec's `simulate` section (None = keep)."""

    method: str | None = None
    rtol: float | None = None
    atol: float | None = None
    t_end: float | None = None
    formulation: str | None = None
    backend: str | None = None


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

    @property
    def exit_code(self) -> int:
        return {"ok": 0, "failed": 3}.get(self.traj.status,
                                          self.traj.interrupt_exit_code or 130)


def run(spec: Spec, output: Path | None = None, request: RunRequest | None = None,
        progress: bool = True) -> RunResult:
    """Run one spec and write its HDF5 result (see the module docstring).

    Raises
    ------
    SpecError
        Bad options or inconsistent/impossible initial data (nothing is written).
    """
    output = Path(output) if output is not None else Path("outputs") / f"{spec.name}.h5"
    sim = simulate(spec, request, progress)
    traj = sim.traj
    summary = {
        "spec": spec.name, "status": traj.status, "message": traj.message,
        "output": str(output), "n_samples": len(traj.t), "metrics": sim.metrics,
        "solver": sim.solver_info, "initial": {"solved": sim.state.solved, "notes": sim.notes,
                                               "moved": [list(m) for m in sim.state.moved]},
    }
    _write(output, spec, sim.state, traj, sim.data, sim.metrics, sim.solver_info, sim.notes)
    return RunResult(traj.status, traj.message, sim.exit_code, output, summary)


def simulate(spec: Spec, request: RunRequest | None = None, progress: bool = False,
             model: CompiledModel | None = None) -> Simulation:
    """Initial data, integration and post-processing of one run (nothing written).

    Parameters
    ----------
    model : CompiledModel, optional
        A model compiled earlier for the same spec (reused by batch tools); its setup
        time is then not counted again.
    """
    options = resolve_options(spec, request or RunRequest())
    started = time.perf_counter()
    if model is None:
        model = CompiledModel(ConstrainedSystem(spec))
    backend, backend_note = _select_backend(spec, model, options, options.method)
    if backend is None:
        return _simulate(spec, options, model, None, backend_note, progress, started)
    backend.install(model)
    try:
        return _simulate(spec, options, model, backend, backend_note, progress, started)
    finally:
        backend.uninstall(model)  # a model reused by a later Python run stays pure


def _simulate(spec, options, model, backend, backend_note, progress, started) -> Simulation:
    p = model.p
    state = consistent_initial_state(model)  # may raise SpecError: nothing written
    dynamics = ConstrainedDynamics(model, p)
    formulation = FORMULATIONS[options.formulation](dynamics, options)
    t0, t1 = options.t_start, options.t_end
    rhs = formulation.rhs
    if backend is not None:
        dynamics.evaluate_terms = backend.terms
        rhs = backend.rhs_function(p, options.formulation, options.baumgarte_alpha,
                                   options.baumgarte_beta)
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
    with _SignalGuard():
        try:
            if backend is not None:
                traj = compiled.integrate(
                    backend, p, options.formulation, t0, y0, t1, times, rtol=options.rtol,
                    atol=options.atol, max_steps=options.max_steps,
                    max_wall_time=options.max_wall_time, alpha=options.baumgarte_alpha,
                    beta=options.baumgarte_beta, progress=display)
                dynamics.n_evaluations += traj.nfev
            else:
                traj = integrate(formulation, method, t0, y0, t1, times, rtol=options.rtol,
                                 atol=options.atol, max_steps=options.max_steps,
                                 max_wall_time=options.max_wall_time, progress=display)
        finally:
            display.close()
    integrate_s = time.perf_counter() - integrate_started

    data = _post_process(spec, model, dynamics, traj,
                         backend.residuals if backend is not None else None)
    notes = list(state.notes)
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
    return Simulation(spec, state, traj, data, metrics, solver_info, notes)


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


def _write(path, spec: Spec, state, traj, data, metrics, solver_info, notes) -> None:
    from .results import set_attrs, write_atomic, write_dataset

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
            **_versions(),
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

    write_atomic(path, fill)


__all__ = ["run", "RunRequest", "RunResult", "METHODS"]
