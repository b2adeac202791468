"""Figures 1 and 2: Example 1, the nonautonomous parabola x1 = x2**2/2 + g sin t.

Fig. 1 is the solution of the reduced equation (24) (a 1-DOF run in q2 = x2). Fig. 2
compares the 2-DOF integration of Eq. (18) against it: the benchmark is
x1~ = q2**2/2 + g sin t (Eq. 22) from the reduced run, sampled at the same times.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import (
    PAPER,
    Options,
    Run,
    make_meta,
    new_figure,
    require_ok,
    save_png,
    split_inputs,
)

REDUCED = ["x2"]
FULL = ["x1", "x2"]
SHARED = ("k1", "k2", "g", "c2", "c4")

CLAIM_FIG1 = ("Fig. 1(a): q2(t) of the reduced Eq. (24) on [1970, 1990] s and (b) its phase "
              "portrait, for k1 = 1, k2 = -1, g = 1, c2 = c4 = 0.5 (the unconstrained system is "
              "unstable), order 8-9 RK with rtol 2.5e-13, atol 1e-14; q1 = 0 needs no "
              "computation.")
CLAIM_FIG2A = ("Fig. 2(a): the error x1~ - x1 of the 2-DOF integration of Eq. (18) against the "
               "reduced-equation benchmark grows with time.")
CLAIM_FIG2B = ("Fig. 2(b): the constraint error phi1 of Eq. (18) grows with time and is several "
               "orders of magnitude above the error tolerances (rtol 2.5e-13, atol 1e-14).")
CLAIM_FIG2C = ("Fig. 2(c): prescribing dx1/dt = x2 x2_dot + g cos t from the velocity constraint "
               "(Eq. 13) reduces the constraint error by about three orders of magnitude.")
CLAIM_FIG2D = ("Fig. 2(d): x1-bar recomputed from phi1 = 0 (Eq. 12) with x2 of the improved run "
               "reduces the x1 error of Fig. 2(a) by again about three orders of magnitude.")


def _reduced_and_full(plot: str, runs: list[Run], formulations: tuple[str, ...]):
    """(benchmark, other reduced runs, full runs in the order of ``formulations``).

    The benchmark is the reduced run with the smallest rtol; a second reduced run (e.g. at
    the paper's tolerances) only measures how accurate that benchmark itself is.
    """
    reduced = sorted((r for r in runs if r.names == REDUCED),
                     key=lambda r: float(r.solver.get("rtol", 1.0)))
    full = [r for r in runs if r.names == FULL]
    if not 1 <= len(reduced) <= 2 or len(full) < 1 or len(reduced) + len(full) != len(runs):
        raise UsageError(f"plot {plot}: expected one or two reduced-equation runs (coordinates "
                         f"[x2]) and runs of Eq. (18) (coordinates [x1, x2])")
    by_form = {r.formulation: r for r in full}
    missing = [f for f in formulations if f not in by_form]
    if missing or len(by_form) != len(full) or len(full) != len(formulations):
        raise UsageError(f"plot {plot}: expected runs of Eq. (18) with formulation "
                         f"{' and '.join(formulations)}, got "
                         f"{', '.join(r.formulation for r in full)}")
    for r in [*reduced, *full]:
        require_ok(r, plot)
    for r in [*reduced[1:], *full]:
        _same_problem(plot, reduced[0], r)
    return reduced[0], reduced[1:], [by_form[f] for f in formulations]


def _same_problem(plot: str, a: Run, b: Run) -> None:
    for key in SHARED:
        if abs(a.param(key) - b.param(key)) > 1e-12 * max(1.0, abs(a.param(key))):
            raise UsageError(f"plot {plot}: {a.path.name} and {b.path.name} differ in "
                             f"parameter {key} ({a.param(key):g} vs {b.param(key):g})")
    if a.t.shape != b.t.shape or not np.allclose(a.t, b.t, rtol=0, atol=1e-9):
        raise UsageError(f"plot {plot}: {a.path.name} and {b.path.name} are not sampled at the "
                         f"same times (use the same output.every and t_end)")


def benchmark_x1(reduced: Run) -> np.ndarray:
    """x1~ = q2**2/2 + g sin t (Eq. 22) from the reduced run."""
    q2 = reduced.coord("x2")
    return q2 ** 2 / 2 + reduced.param("g") * np.sin(reduced.t)


def _window(opts: Options, run: Run, plot: str) -> tuple[float, float]:
    lo, hi = opts.numbers("window", 2, sep=":")
    if not lo < hi:
        raise UsageError(f"plot {plot}: option window: expected START:END with START < END")
    if lo < run.t[0] - 1e-9 or hi > run.t[-1] + 1e-9:
        raise UsageError(f"plot {plot}: window [{lo:g}, {hi:g}] is outside the run "
                         f"[{run.t[0]:g}, {run.t[-1]:g}] (pass --option window=START:END)")
    return lo, hi


def _at(t: np.ndarray, values: np.ndarray, when: float) -> float:
    """max |values| over t <= when (the error envelope up to that time)."""
    mask = t <= when + 1e-9
    return float(np.max(np.abs(values[mask])))


def _style(ax, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=11)
    ax.grid(True, alpha=0.3)


# --- Fig. 1 -------------------------------------------------------------------------------
def fig01a(inputs, output, options) -> str:
    """Fig. 1(a): q2(t) of the reduced Eq. (24) on a time window (default [1970, 1990])."""
    plot = "fig01a"
    opts = Options(plot, options, {"window": "1970:1990"})
    (run,), _ = split_inputs(plot, inputs, runs=(1, 1), equilibria=(0, 0))
    if run.names != REDUCED:
        raise UsageError(f"plot {plot}: expected the reduced-equation run (coordinates [x2]), "
                         f"got {run.names}")
    require_ok(run, plot)
    lo, hi = _window(opts, run, plot)
    mask = (run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)
    t, q2 = run.t[mask], run.coord("x2")[mask]
    fig = new_figure((8, 4.5))
    ax = fig.add_subplot()
    ax.plot(t, q2, color="tab:blue", lw=1.2)
    ax.set_xlim(lo, hi)
    _style(ax, "t [s]", "q2(t) = x2(t)",
           f"{PAPER}, Fig. 1(a): Example 1, reduced Eq. (24), t in [{lo:g}, {hi:g}] s")
    ax.text(0.01, 0.02, f"k1 = {run.param('k1'):g}, k2 = {run.param('k2'):g}, "
            f"g = {run.param('g'):g}, c2 = {run.param('c2'):g}, c4 = {run.param('c4'):g}; "
            f"{run.solver.get('method', '')} rtol {float(run.solver.get('rtol', 0)):g}, "
            f"atol {float(run.solver.get('atol', 0)):g}", transform=ax.transAxes, fontsize=8)
    measured = {"window": [lo, hi], "q2_min": float(q2.min()), "q2_max": float(q2.max())}
    caption = (f"q2(t) on [{lo:g}, {hi:g}] s from Eq. (24): {q2.min():.4f} <= q2 <= "
               f"{q2.max():.4f}")
    save_png(fig, output, plot, make_meta(
        plot, "Fig. 1(a)", caption, "q2(t) = x2(t) of the reduced equation (24), a time window",
        CLAIM_FIG1, measured, [run.describe()]))
    return caption


def fig01b(inputs, output, options) -> str:
    """Fig. 1(b): phase portrait (q2, q2_dot) of the nonautonomous reduced Eq. (24)."""
    plot = "fig01b"
    opts = Options(plot, options, {"window": ""})
    (run,), _ = split_inputs(plot, inputs, runs=(1, 1), equilibria=(0, 0))
    if run.names != REDUCED:
        raise UsageError(f"plot {plot}: expected the reduced-equation run (coordinates [x2]), "
                         f"got {run.names}")
    require_ok(run, plot)
    if opts.text("window"):
        lo, hi = _window(opts, run, plot)
    else:
        lo, hi = float(run.t[0]), float(run.t[-1])
    mask = (run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)
    q2, v2 = run.coord("x2")[mask], run.vel("x2")[mask]
    fig = new_figure((7, 6))
    ax = fig.add_subplot()
    ax.plot(q2, v2, color="tab:blue", lw=0.25, alpha=0.6)
    ax.plot(q2[0], v2[0], "o", color="k", ms=5, label=f"start t = {lo:g} s")
    ax.legend(loc="upper right", fontsize=8)
    _style(ax, "q2 = x2", "q2_dot = x2_dot",
           f"{PAPER}, Fig. 1(b): phase portrait of Eq. (24), t in [{lo:g}, {hi:g}] s")
    measured = {"window": [lo, hi], "q2_abs_max": float(np.max(np.abs(q2))),
                "q2_dot_abs_max": float(np.max(np.abs(v2)))}
    caption = (f"phase portrait of Eq. (24) on [{lo:g}, {hi:g}] s: bounded, |q2| <= "
               f"{measured['q2_abs_max']:.4f}, |q2_dot| <= {measured['q2_dot_abs_max']:.4f}")
    save_png(fig, output, plot, make_meta(
        plot, "Fig. 1(b)", caption, "(q2, q2_dot) phase portrait of the reduced equation (24)",
        CLAIM_FIG1, measured, [run.describe()]))
    return caption


# --- Fig. 2 -------------------------------------------------------------------------------
def fig02a(inputs, output, options) -> str:
    """Fig. 2(a): x1~ - x1, Eq. (18) integrated with `standard` against the reduced Eq. (24)."""
    plot = "fig02a"
    Options(plot, options, {})
    runs, _ = split_inputs(plot, inputs, runs=(2, 3), equilibria=(0, 0))
    red, others, (std,) = _reduced_and_full(plot, runs, ("standard",))
    ref = benchmark_x1(red)
    err = ref - std.coord("x1")
    return _error_plot(plot, output, std.t, err, "x1~ - x1",
                       "Fig. 2(a): x1 error of Eq. (18), formulation standard",
                       "the error x1~(t) - x1(t): x1 from Eq. (18) (standard), x1~ = q2**2/2 + "
                       "g sin t from the reduced run", CLAIM_FIG2A, [red, *others, std],
                       "x1_error", benchmark=(red, others, ref))


def fig02d(inputs, output, options) -> str:
    """Fig. 2(d): x1~ - x1-bar, x1-bar recovered from phi = 0 in the constraint-velocity run."""
    plot = "fig02d"
    Options(plot, options, {})
    runs, _ = split_inputs(plot, inputs, runs=(2, 4), equilibria=(0, 0))
    n_full = sum(r.names == FULL for r in runs)
    forms = ("constraint-velocity", "standard") if n_full == 2 else ("constraint-velocity",)
    red, others, full = _reduced_and_full(plot, runs, forms)
    cv = full[0]
    if cv.q_recovered is None:
        raise UsageError(f"plot {plot}: {cv.path} has no q_recovered dataset (add "
                         f"output.include: [q_recovered] to the spec)")
    ref = benchmark_x1(red)
    err = ref - cv.q_recovered[:, cv.names.index("x1")]
    extra = {}
    if len(full) == 2:
        err_a = ref - full[1].coord("x1")
        extra = {"ratio_to_fig02a_max": float(np.max(np.abs(err_a)) / np.max(np.abs(err))),
                 "fig02a_max_abs": float(np.max(np.abs(err_a)))}
    return _error_plot(plot, output, cv.t, err, "x1~ - x1-bar",
                       "Fig. 2(d): x1 recovered from phi = 0, constraint-velocity run",
                       "the error x1~(t) - x1-bar(t): x1-bar from phi1 = 0 (Eq. 12) with x2 of "
                       "the constraint-velocity run of Eq. (18)", CLAIM_FIG2D,
                       [red, *others, *full], "x1_error", extra, benchmark=(red, others, ref))


def fig02b(inputs, output, options) -> str:
    """Fig. 2(b): the constraint residual phi1(t) of Eq. (18) with `standard`."""
    plot = "fig02b"
    Options(plot, options, {})
    runs, _ = split_inputs(plot, inputs, runs=(1, 1), equilibria=(0, 0))
    std = _single(plot, runs, "standard")
    return _residual_plot(plot, output, std, None, "Fig. 2(b): constraint error of Eq. (18), "
                          "formulation standard", CLAIM_FIG2B)


def fig02c(inputs, output, options) -> str:
    """Fig. 2(c): the residual phi1(t) with `constraint-velocity` (optionally vs standard)."""
    plot = "fig02c"
    Options(plot, options, {})
    runs, _ = split_inputs(plot, inputs, runs=(1, 2), equilibria=(0, 0))
    cv = _single(plot, [r for r in runs if r.formulation == "constraint-velocity"][:1] or runs,
                 "constraint-velocity")
    others = [r for r in runs if r is not cv]
    std = _single(plot, others, "standard") if others else None
    if std is not None:
        _same_problem(plot, cv, std)
    return _residual_plot(plot, output, cv, std, "Fig. 2(c): constraint error of Eq. (18), "
                          "formulation constraint-velocity", CLAIM_FIG2C)


def _single(plot: str, runs: list[Run], formulation: str) -> Run:
    if len(runs) != 1 or runs[0].names != FULL:
        raise UsageError(f"plot {plot}: expected a run of Eq. (18) (coordinates [x1, x2])")
    run = runs[0]
    if run.formulation != formulation:
        raise UsageError(f"plot {plot}: {run.path}: expected formulation {formulation}, got "
                         f"{run.formulation}")
    if run.holonomic is None:
        raise UsageError(f"plot {plot}: {run.path}: no holonomic residual in the file")
    require_ok(run, plot)
    return run


def residual_summary(run: Run) -> dict:
    phi = run.holonomic[:, 0]
    t = run.t
    rtol = float(run.solver.get("rtol", np.nan))
    atol = float(run.solver.get("atol", np.nan))
    out = {"max_abs": float(np.max(np.abs(phi))), "final_abs": float(abs(phi[-1])),
           "t_end": float(t[-1]), "rtol": rtol, "atol": atol,
           "max_abs_over_rtol": float(np.max(np.abs(phi)) / rtol)}
    for when in (200.0, 400.0, 1000.0):
        if t[-1] >= when - 1e-9:
            out[f"max_abs_t{int(when)}"] = _at(t, phi, when)
    return out


def _residual_plot(plot, output, run: Run, other: Run | None, title: str, claim: str) -> str:
    phi = run.holonomic[:, 0]
    summ = residual_summary(run)
    fig = new_figure((8, 4.8))
    ax = fig.add_subplot()
    ax.plot(run.t, phi, color="tab:blue", lw=0.6)
    ax.axhline(0, color="k", lw=0.5)
    _style(ax, "t [s]", "phi1 = x1 - x2**2/2 - g sin t", f"{PAPER}, {title}")
    lines = [f"max |phi1| = {summ['max_abs']:.3g} = {summ['max_abs_over_rtol']:.3g} x rtol "
             f"(rtol {summ['rtol']:g}, atol {summ['atol']:g})"]
    measured = dict(summ)
    if other is not None:
        ref = residual_summary(other)
        measured["standard_max_abs"] = ref["max_abs"]
        measured["reduction_factor"] = ref["max_abs"] / summ["max_abs"]
        lines.append(f"standard run: max |phi1| = {ref['max_abs']:.3g}; reduction "
                     f"{measured['reduction_factor']:.3g}x")
        for key in ("max_abs_t400", "max_abs_t200"):
            if key in summ and key in ref:
                measured[f"reduction_factor_{key[8:]}"] = ref[key] / summ[key]
    ax.text(0.01, 0.97, "\n".join(lines), transform=ax.transAxes, va="top", fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
    ax.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
    caption = (f"phi1 residual ({run.formulation}): max |phi1| = {summ['max_abs']:.3g} on "
               f"[0, {summ['t_end']:g}] s ({summ['max_abs_over_rtol']:.3g} x rtol)")
    if other is not None:
        caption += f"; {measured['reduction_factor']:.3g}x below standard"
    save_png(fig, output, plot, make_meta(
        plot, title.split(":")[0], caption,
        f"the constraint residual phi1(t) of the {run.formulation} integration of Eq. (18)",
        claim, measured, [r.describe() for r in (run, other) if r is not None]))
    return caption


def _error_plot(plot, output, t, err, ylabel, title, shows, claim, runs, key, extra=None,
                benchmark=None):
    fig = new_figure((8, 5.2))
    ax = fig.add_subplot()
    ax.plot(t, err, color="tab:blue", lw=0.6)
    ax.axhline(0, color="k", lw=0.5)
    _style(ax, "t [s]", ylabel, f"{PAPER}, {title}")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
    measured = {f"{key}_max_abs": float(np.max(np.abs(err))),
                f"{key}_final_abs": float(abs(err[-1])), "t_end": float(t[-1])}
    for when in (200.0, 400.0, 1000.0):
        if t[-1] >= when - 1e-9:
            measured[f"{key}_max_abs_t{int(when)}"] = _at(t, err, when)
    measured.update(extra or {})
    lines = []
    if benchmark is not None:
        red, others, ref = benchmark
        measured["benchmark_rtol"] = float(red.solver.get("rtol", np.nan))
        measured["benchmark_atol"] = float(red.solver.get("atol", np.nan))
        lines.append(f"benchmark x1~: reduced Eq. (24), rtol {measured['benchmark_rtol']:g}, "
                     f"atol {measured['benchmark_atol']:g}")
        for other in others:
            diff = benchmark_x1(other) - ref
            measured["paper_tolerance_benchmark_error_max_abs"] = float(np.max(np.abs(diff)))
            lines.append(f"x1~ of Eq. (24) at rtol {float(other.solver.get('rtol', 0)):g} "
                         f"differs from the benchmark by up to {np.max(np.abs(diff)):.3g}")
    lines.insert(0, f"max |{ylabel}| = {measured[f'{key}_max_abs']:.3g} on [0, {t[-1]:g}] s")
    if "ratio_to_fig02a_max" in measured:
        lines.insert(1, f"Fig. 2(a) (standard): {measured['fig02a_max_abs']:.3g}; ratio "
                     f"{measured['ratio_to_fig02a_max']:.3g}x")
    ax.text(0.01, 0.97, "\n".join(lines), transform=ax.transAxes, va="top", fontsize=7.5,
            bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "none"})
    caption = f"{ylabel}: max {measured[f'{key}_max_abs']:.3g} on [0, {t[-1]:g}] s"
    if "ratio_to_fig02a_max" in measured:
        caption += f", {measured['ratio_to_fig02a_max']:.3g}x below Fig. 2(a)"
    save_png(fig, output, plot, make_meta(plot, title.split(":")[0], caption, shows, claim,
                                          measured, [r.describe() for r in runs]))
    return caption
