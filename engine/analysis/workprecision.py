"""`cdyn workprecision`: error against work for methods x formulations x tolerances.

Error measures follow the IVP Test Set (Mazzia & Magherini):

    scd   = -log10( max_i |y_i - yref_i| / |yref_i| )                 (relative; absolute
                                                                       where yref_i = 0)
    mescd = -log10( max_i |y_i - yref_i| / (atol/rtol + |yref_i|) )   (mixed)

over the chosen components at t_end. The reference is the spec's `reference` section
(closed-form q(t), or values with their source), else computed by cdyn at much tighter
tolerance with the reference methods (the records with a ``reference_rtol``: one per
family, DOP853 and Radau) whose agreement is reported; such a reference is limited by
double precision, and says so. With ``--reference-digits N`` (small systems) the
reference comes from mpmath's arbitrary-precision Taylor integrator instead.

Work is timed as DiffEqDevTools' ``WorkPrecisionSet`` does with ``numruns``: every point is
run ``repeat`` times after one untimed warm-up run of its method and formulation (first
calls generate code); where DiffEqDevTools keeps the fastest run, every run's times are
kept here. Two times per run: ``stepping_s``, the
method's own work (its steps, first step size, dense output and the formulation's
corrections; measured in C around the stepping, on Python around the solver's calls), and
``integrate_s``, the whole integration including the fixed per-run cost around it (driver,
sample storage, the compiled run's Python audits), whose difference is ``overhead_s``. A
point is the median of its runs, its spread their minimum, quartiles and maximum. The work
axis of the plot is one of :data:`WORK_AXES`: ``stepping`` (default: on small systems the
fixed cost hides the method), ``integrate``, ``nfev`` or ``steps`` (exact counts).
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import sympy as sp

from cdyn.engine.contract.methods import reference_methods
from cdyn.engine.errors import UsageError
from cdyn.engine.io.hdf5 import (
    set_attrs,
    set_string_list_attr,
    write_atomic,
    write_string_dataset,
)
from cdyn.engine.io.netcdf import attach, label_scale
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.initial import consistent_initial_state
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.analysis_sections import WORK_AXIS_NAMES
from cdyn.engine.spec.document import Spec
from cdyn.engine.spec.options import FORMULATION_NAMES, METHOD_NAMES
from cdyn.engine.spec.run_sections import MAX_SAMPLES

FORMAT = "cdyn.workprecision"
FORMAT_VERSION = 1
DEFAULT_TOLERANCES = "1e-4:1e-12:9"
#: Method -> rtol of the computed reference's runs (the records' reference_rtol: the
#: tightest each scipy solver takes; scipy floors rtol at 100 eps).
REFERENCE_RTOL = reference_methods()
#: The study's default methods (`cdyn workprecision` without --methods or the spec's
#: `workprecision.methods`): the reference methods, one of each family.
DEFAULT_METHODS = tuple(REFERENCE_RTOL)
#: The computed reference is accepted when its two runs agree to this relative error.
REFERENCE_AGREEMENT = 1e-9
#: The work axes of the plot (the spec reader's names, in its order): name -> the axis label.
WORK_AXES = dict(zip(WORK_AXIS_NAMES, (
    "stepping time per run (s): the method's steps and dense output, not the driver",
    "whole integration time per run (s): stepping + fixed per-run overhead",
    "right-hand-side evaluations (nfev)",
    "accepted steps",
), strict=True))
DEFAULT_WORK = WORK_AXIS_NAMES[0]
#: The two timings each run records (Row.stepping_runs_s, Row.integrate_runs_s).
TIMINGS = ("stepping", "integrate")


@dataclass
class Row:
    method: str
    formulation: str
    rtol: float
    atol: float
    status: str
    message: str
    setup_s: float
    integrate_s: float  # median over the repeats
    stepping_s: float  # median over the repeats
    overhead_s: float  # median over the repeats of integrate_s - stepping_s
    n_steps: int
    nfev: int
    error: float  # max |y - yref| over the components
    scd: float
    mescd: float
    max_abs_holonomic: float
    max_abs_holonomic_rate: float
    max_abs_nonholonomic: float
    max_rel_drift: float  # over all invariants
    integrate_runs_s: list = field(default_factory=list)  # (repeat,) every timed run
    stepping_runs_s: list = field(default_factory=list)  # (repeat,)

    def spread(self, timing: str) -> Spread:
        """Minimum, quartiles, median and maximum of ``timing`` (stepping or integrate)
        over the repeats."""
        return Spread.of(getattr(self, f"{timing}_runs_s"))

    def work(self, axis: str) -> Spread:
        """The point's work on ``axis`` (one of WORK_AXES); counts have no spread."""
        if axis in TIMINGS:
            return self.spread(axis)
        count = float(self.nfev if axis == "nfev" else self.n_steps)
        return Spread(count, count, count, count, count)


@dataclass(frozen=True)
class Spread:
    """Order statistics of one point's repeated timings (numpy's linear percentiles)."""

    min: float
    q1: float
    median: float
    q3: float
    max: float

    @classmethod
    def of(cls, values) -> Spread:
        v = np.asarray(values, dtype=float)
        if v.size == 0:
            return cls(*([math.nan] * 5))
        return cls(*(float(x) for x in np.percentile(v, [0, 25, 50, 75, 100])))


@dataclass
class Reference:
    t: float
    values: np.ndarray  # (k,) components at t
    names: list
    how: str
    double_precision_limited: bool


def parse_tolerances(text) -> list[float]:
    """``"1e-4:1e-12:9"`` (log-spaced, inclusive) or ``"1e-6,1e-8"`` or a list."""
    try:
        if isinstance(text, list | tuple):
            values = [float(v) for v in text]
        elif ":" in str(text):
            start, stop, count = str(text).split(":")
            values = list(np.logspace(math.log10(float(start)), math.log10(float(stop)),
                                      int(count)))
        else:
            values = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"--tolerances: cannot read '{text}' (use 1e-4:1e-12:9 or "
                         "1e-6,1e-8)") from None
    if not values or any(not (v > 0 and math.isfinite(v)) for v in values):
        raise UsageError(f"--tolerances: must be positive numbers, got '{text}'")
    return values


def components(spec: Spec, which: str) -> list[str]:
    names = list(spec.coordinates)
    vel = [c + "_dot" for c in names]
    return {"q": names, "q_dot": vel, "all": names + vel}[which]


def _pick(sim, names: list[str]) -> np.ndarray:
    spec = sim.spec
    q, qd = sim.data["q"][-1], sim.data["q_dot"][-1]
    lookup = {c: q[i] for i, c in enumerate(spec.coordinates)}
    lookup.update({c + "_dot": qd[i] for i, c in enumerate(spec.coordinates)})
    return np.array([lookup[n] for n in names], dtype=float)


#: Largest n for the extended-precision reference (it integrates the symbolic Eq. 5).
EXTENDED_MAX_N = 8


def extended_reference(spec: Spec, t_end: float, names: list[str], model: LambdifiedModel,
                       digits: int) -> Reference:
    """Reference by mpmath's Taylor-series integrator (``mpmath.odefun``) at ``digits``
    significant digits, from the same (double) initial state every run uses, checked
    against a second integration at ``digits + 10``.

    The first-order system is y = [q, q_dot], y' = [q_dot, q_ddot] with q_ddot the symbolic
    Eq. (5) (parameters substituted exactly), evaluated in mpmath arithmetic.
    """
    import mpmath

    system = model.system
    if system.n > EXTENDED_MAX_N:
        raise UsageError(f"--reference-digits: the extended-precision reference needs the "
                         f"symbolic acceleration; n = {system.n} > {EXTENDED_MAX_N}")
    state = consistent_initial_state(model)
    subs = spec.parameter_substitution()
    acc = [e.xreplace(subs) for e in system.acceleration]
    f = sp.lambdify([system.t, list(system.q), list(system.q_dot)], acc, modules="mpmath")
    n = system.n
    t0 = spec.simulate.t_start
    index = {c: i for i, c in enumerate(spec.coordinates)}
    index.update({c + "_dot": n + i for i, c in enumerate(spec.coordinates)})
    results = []
    for dps in (digits, digits + 10):
        with mpmath.workdps(dps):
            y0 = [mpmath.mpf(float(v)) for v in list(state.q0) + list(state.q_dot0)]
            solution = mpmath.odefun(lambda t, y: list(y[n:]) + list(f(t, y[:n], y[n:])),
                                     mpmath.mpf(t0), y0)
            y = solution(mpmath.mpf(t_end))
            results.append([y[index[name]] for name in names])
    with mpmath.workdps(digits + 10):
        diff = max(abs(a - b) / max(abs(b), mpmath.mpf(10) ** (-digits - 10))
                   for a, b in zip(results[0], results[1], strict=True))
    values = np.array([float(v) for v in results[1]])
    how = (f"mpmath Taylor integration (odefun) at {digits} digits, agreeing with a run at "
           f"{digits + 10} digits to a relative {float(diff):.1e}; from the runs' double "
           "initial state")
    return Reference(t_end, values, names, how, False)


def reference(spec: Spec, t_end: float, names: list[str], model: LambdifiedModel,
              digits: int | None = None) -> Reference:
    """The reference solution at t_end (see the module docstring)."""
    if digits is not None:
        return extended_reference(spec, t_end, names, model, digits)
    ref = spec.reference
    if ref.get("q") or ref.get("q_dot"):
        exprs = {**ref.get("q", {}), **ref.get("q_dot", {})}
        missing = [n for n in names if n not in exprs]
        if missing:
            raise UsageError(f"reference: no closed form for {', '.join(missing)} (needed by "
                             "--components)")
        values = np.array([float(sp.N(exprs[n].xreplace({spec.t: sp.Float(t_end, 30)}), 30))
                           for n in names])
        return Reference(t_end, values, names, "closed form from the spec's reference "
                         "section (exact to double rounding)", False)
    if ref.get("values"):
        t_ref = ref.get("t", spec.simulate.t_end)
        if abs(t_ref - t_end) > 1e-12 * max(1.0, abs(t_end)):
            raise UsageError(f"reference: values are given at t = {t_ref:g}, not at the "
                             f"requested t_end = {t_end:g}")
        missing = [n for n in names if n not in ref["values"]]
        if missing:
            raise UsageError(f"reference: no value for {', '.join(missing)}")
        values = np.array([ref["values"][n] for n in names])
        source = ref.get("source") or "source not given"
        return Reference(t_end, values, names, f"values from the spec ({source})", True)
    runs = {}
    for method, rtol in REFERENCE_RTOL.items():
        sim = simulate(spec, RunRequest(method=method, rtol=rtol, atol=rtol * 1e-2,
                                        t_end=t_end, formulation="constraint-velocity"
                                        if spec.holonomic or spec.nonholonomic else "standard"),
                       model=model)
        if sim.traj.status != "ok":
            raise UsageError(f"reference: the {method} reference run failed: "
                             f"{sim.traj.message}")
        runs[method] = _pick(sim, names)
    # The first run is the reference; the others say how far it is to be trusted.
    a, *others = runs.values()
    agreement = max((float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-300)))
                     for b in others), default=math.nan)
    how = (f"computed by cdyn: {' and '.join(f'{m} rtol {r:g}' for m, r in REFERENCE_RTOL.items())}"
           f" (constraint-velocity) agree to a relative {agreement:.2e}; limited by double "
           "precision")
    if agreement > REFERENCE_AGREEMENT:
        how += f" (WARNING: agreement worse than {REFERENCE_AGREEMENT:g}; errors below it " \
            "are not resolved)"
    return Reference(t_end, a, names, how, True)


def study(spec: Spec, methods: list[str], formulations: list[str], tolerances: list[float],
          t_end: float | None = None, repeat: int = 1, which: str = "q",
          atol_ratio: float = 1.0, progress=None, reference_digits: int | None = None,
          warmup: bool = True, samples: int | None = None) -> tuple[list[Row], Reference]:
    """Run every combination ``repeat`` times (after one untimed ``warmup`` run of each
    method and formulation); returns the rows and the reference used.

    ``samples`` replaces the spec's output times by that many evenly spaced ones (t0 and
    t_end included): the dense output at the sample times is part of the stepping time,
    so ``samples=2`` times the steps alone (the drift columns then see t0 and t_end only).
    """
    if samples is not None:
        if not 2 <= samples <= MAX_SAMPLES:
            raise UsageError(f"--samples: must be at least 2 and at most {MAX_SAMPLES}, "
                             f"got {samples}")
        spec = replace(spec, output=replace(spec.output, samples=samples, every=None,
                                            times=None))
    for m in methods:
        if m not in METHOD_NAMES or m == "auto":
            raise UsageError(f"--methods: unknown method '{m}'")
    for f in formulations:
        if f not in FORMULATION_NAMES:
            raise UsageError(f"--formulations: unknown formulation '{f}'")
    started = time.perf_counter()
    model = LambdifiedModel(ConstrainedSystem(spec))
    model.dynamics  # noqa: B018  (generate once; every run below reuses it)
    setup_s = time.perf_counter() - started
    t_end = spec.simulate.t_end if t_end is None else t_end
    names = components(spec, which)
    ref = reference(spec, t_end, names, model, reference_digits)
    rows: list[Row] = []
    for method in methods:
        for formulation in formulations:
            for k, rtol in enumerate(tolerances):
                atol = rtol * atol_ratio
                request = RunRequest(method=method, rtol=rtol, atol=atol, t_end=t_end,
                                     formulation=formulation)
                if warmup and k == 0:  # first calls (code generation, caches): not timed
                    simulate(spec, request, model=model)
                runs = {timing: [] for timing in TIMINGS}
                sim = None
                for _ in range(max(1, repeat)):
                    sim = simulate(spec, request, model=model)
                    for timing in TIMINGS:
                        runs[timing].append(float(sim.solver_info[f"{timing}_s"]))
                rows.append(_row(sim, method, formulation, rtol, atol, setup_s, runs, ref))
                if progress is not None:
                    progress(rows[-1])
    return rows, ref


def _row(sim, method, formulation, rtol, atol, setup_s, runs: dict, ref: Reference) -> Row:
    m = sim.metrics
    drift = max((v for k, v in m.items() if k.startswith("max_rel_drift_")), default=math.nan)
    if sim.traj.status == "ok":
        y = _pick(sim, ref.names)
        err = np.abs(y - ref.values)
        rel = np.where(ref.values != 0, err / np.maximum(np.abs(ref.values), 1e-300), err)
        error = float(err.max())
        scd = -math.log10(max(float(rel.max()), 1e-300))
        mescd = -math.log10(max(float(np.max(err / (atol / rtol + np.abs(ref.values)))),
                                1e-300))
    else:
        error = scd = mescd = math.nan
    whole, stepping = runs["integrate"], runs["stepping"]
    overhead = [a - b for a, b in zip(whole, stepping, strict=True)]
    return Row(method, formulation, rtol, atol, sim.traj.status, sim.traj.message, setup_s,
               statistics.median(whole), statistics.median(stepping),
               statistics.median(overhead), int(sim.solver_info["n_steps"]),
               int(sim.solver_info["nfev"]), error, scd, mescd,
               m.get("max_abs_holonomic", math.nan), m.get("max_abs_holonomic_rate", math.nan),
               m.get("max_abs_nonholonomic", math.nan), drift, list(whole), list(stepping))


def table(rows: list[Row], ref: Reference) -> str:
    """The rows as text: times in ms, the stepping time's median and [min, max]."""
    repeats = len(rows[0].stepping_runs_s) if rows else 0
    lines = [f"reference at t = {ref.t:g}: {ref.how}",
             f"times: median of {repeats} run(s) per point; step = the method's stepping, "
             "total = the whole integration (step + fixed per-run overhead)",
             f"{'method':<7} {'formulation':<20} {'rtol':>8} {'status':<7} {'step ms':>8} "
             f"{'[min, max]':>17} {'total ms':>8} {'steps':>7} {'nfev':>8} {'error':>10} "
             f"{'scd':>6} {'mescd':>6} {'|phi|max':>10} {'|psi|max':>10} {'drift':>10}"]
    for r in rows:
        spread = r.spread("stepping")
        lines.append(f"{r.method:<7} {r.formulation:<20} {r.rtol:>8.1e} {r.status:<7} "
                     f"{1e3 * r.stepping_s:>8.3f} "
                     f"{f'[{1e3 * spread.min:.3f}, {1e3 * spread.max:.3f}]':>17} "
                     f"{1e3 * r.integrate_s:>8.3f} {r.n_steps:>7d} {r.nfev:>8d} "
                     f"{r.error:>10.3e} {r.scd:>6.2f} {r.mescd:>6.2f} "
                     f"{r.max_abs_holonomic:>10.3e} {r.max_abs_nonholonomic:>10.3e} "
                     f"{r.max_rel_drift:>10.3e}")
    return "\n".join(lines)


def write(path: Path, rows: list[Row], ref: Reference, spec: Spec) -> None:
    """Write the work-precision table and its reference to the HDF5 file ``path``."""
    def fill(f):
        set_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION,
                      "spec_name": spec.name, "spec_text": spec.text,
                      "reference_how": ref.how, "reference_t": ref.t,
                      "reference_double_precision_limited": ref.double_precision_limited})
        # netCDF dimensions in the root (visible to the groups): `row` numbers the table's
        # rows, `reference_component` names the reference's values, so xarray's
        # open_datatree gives named dimensions instead of phony_dim_*.
        row = label_scale(f, "row", list(range(len(rows))), {"long_name": "row of the table"})
        component = label_scale(f, "reference_component", list(ref.names),
                                {"long_name": "component of the reference solution"})
        values = f.create_dataset("reference/values", data=np.asarray(ref.values, dtype=float))
        set_string_list_attr(values, "names", ref.names)
        if values.ndim == 1 and values.shape[0] == component.shape[0]:
            attach(values, component)
        repeats = len(rows[0].stepping_runs_s) if rows else 0
        run = label_scale(f, "run", list(range(repeats)), {"long_name": "timed repetition"})
        g = f.create_group("rows")
        for key in Row.__dataclass_fields__:
            column = [getattr(r, key) for r in rows]
            if key.endswith("_runs_s"):  # (row, run): every timed run of every point
                g.create_dataset(key, data=np.asarray(column, dtype=float).reshape(
                    len(rows), repeats))
                attach(g[key], row, run)
                continue
            if isinstance(column[0] if column else 0.0, str):
                write_string_dataset(g, key, column)
            else:
                g.create_dataset(key, data=np.asarray(column, dtype=float))
            attach(g[key], row)
        for timing in TIMINGS:  # the spread of each point's runs
            spreads = [r.spread(timing) for r in rows]
            for stat in ("min", "q1", "q3", "max"):
                key = f"{timing}_s_{stat}"
                g.create_dataset(key, data=np.asarray([getattr(x, stat) for x in spreads],
                                                      dtype=float))
                attach(g[key], row)

    write_atomic(Path(path), fill)


__all__ = ["study", "table", "write", "parse_tolerances", "Row", "Spread", "WORK_AXES",
           "asdict"]
