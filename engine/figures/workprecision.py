"""The work-precision figure of `cdyn workprecision --plot`: error against work.

Left panel: the error at t_end against the chosen work (one of
:data:`cdyn.engine.analysis.workprecision.WORK_AXES`), one line per method and formulation
through the points' medians, labelled with log10 rtol. A timed axis draws each point's
spread over its repeated runs: a thin bar from the fastest to the slowest run and a thick
bar over the quartiles (both collapse to the point with one run; counts have none).
Right panel: the largest constraint residual of the run against the same work.
The axis label says what the work is and how many runs each point is.
"""

from __future__ import annotations

import math
from pathlib import Path

from cdyn.engine.analysis.workprecision import TIMINGS, WORK_AXES, Reference, Row
from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import new_figure
from cdyn.engine.figures.output import FORMATS, save_figure

#: Smallest work drawn on the log axis (a timer's resolution; a count is at least 1).
MIN_WORK = 1e-9


def _drift(r: Row) -> float:
    values = [v for v in (r.max_abs_holonomic, r.max_abs_nonholonomic) if not math.isnan(v)]
    return max(values + [1e-18])


def axis_label(work: str, rows: list[Row]) -> str:
    """The x label: what the work is, and for a timed axis the repeats and the bars."""
    label = WORK_AXES[work]
    if work in TIMINGS:
        repeats = len(rows[0].stepping_runs_s) if rows else 0
        label += (f"\nmedian of {repeats} run(s); thin bar: min-max, thick bar: quartiles"
                  if repeats > 1 else "\none run per point (no spread: use --repeat)")
    return label


def check_flags(path: Path | None, work: str | None) -> None:
    """Refuse (UsageError) a ``--plot`` file of another format or an unknown ``--work``."""
    if work is not None and work not in WORK_AXES:
        raise UsageError(f"--work: must be one of {', '.join(WORK_AXES)}, got '{work}'")
    if path is not None and Path(path).suffix.lower() not in FORMATS:
        raise UsageError(f"--plot: {path}: expected a file name ending in "
                         f"{' or '.join(FORMATS)}")


def plot(path: Path, rows: list[Row], ref: Reference, spec, work: str = "stepping") -> None:
    """Draw the figure (see the module docstring) to ``path`` (.png, .svg or .pdf)."""
    check_flags(path, work)
    fig = new_figure(figsize=(12, 5.4), constrained_layout=True)
    axes = fig.subplots(1, 2)
    groups: dict[tuple[str, str], list[Row]] = {}
    for r in rows:
        groups.setdefault((r.method, r.formulation), []).append(r)
    for (method, formulation), rs in groups.items():
        ok = [r for r in rs if r.status == "ok" and r.error > 0]
        if not ok:
            continue
        label = f"{method} / {formulation}"
        spreads = [r.work(work) for r in ok]
        xs = [max(s.median, MIN_WORK) for s in spreads]
        (line,) = axes[0].loglog(xs, [r.error for r in ok], "o-", label=label)
        colour = line.get_color()
        for ax, ys in ((axes[0], [r.error for r in ok]), (axes[1], [_drift(r) for r in ok])):
            if work in TIMINGS:
                for s, y in zip(spreads, ys, strict=True):
                    ax.plot([max(s.min, MIN_WORK), max(s.max, MIN_WORK)], [y, y], "-",
                            color=colour, lw=0.8, alpha=0.8)
                    ax.plot([max(s.q1, MIN_WORK), max(s.q3, MIN_WORK)], [y, y], "-",
                            color=colour, lw=3.5, alpha=0.45, solid_capstyle="butt")
        for x, r in zip(xs, ok, strict=True):
            axes[0].annotate(f"{math.log10(r.rtol):.0f}", (x, r.error), fontsize=7,
                             xytext=(3, 3), textcoords="offset points")
        axes[1].loglog(xs, [_drift(r) for r in ok], "s--", color=colour, label=label)
    xlabel = axis_label(work, rows)
    axes[0].set_xlabel(xlabel)
    axes[0].set_ylabel(f"max |error| at t = {ref.t:g}")
    axes[0].set_title(f"{spec.name}: work-precision, work = {work} (labels: log10 rtol)")
    axes[1].set_xlabel(xlabel)
    axes[1].set_ylabel("max constraint residual over the run")
    axes[1].set_title("constraint drift")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"reference: {ref.how}", fontsize=8)
    title = f"{spec.name}: work-precision ({work})"
    save_figure(fig, Path(path), "workprecision",
                {"title": title, "caption": f"error at t = {ref.t:g} against {WORK_AXES[work]}",
                 "work": work, "reference": ref.how})
