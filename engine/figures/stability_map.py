"""A map over two swept parameters, drawn from a sweep's ``summary.h5`` (`cdyn sweep`).

For equilibria sweeps (``--task equilibria``) each point shows every verdict among the
equilibrium sets found at those parameter values: its square is split into one stripe
per verdict present (the colours of :mod:`._common`: green stable, dark green
asymptotically stable, orange inconclusive, red unstable; grey: none found), with the
number of sets of that verdict written in the stripe when the map is small enough to
read it. (A point coloured by one verdict would hide, say, the unstable top between two
stable minima.) For run sweeps a point is coloured by the run's status, or by a summary
column (``--option metric=NAME``, e.g. ``max_abs_holonomic``) on a colour scale. Failed
tasks are black crosses in every mode. The legend stands outside the axes. A sweep over
one parameter is drawn as curves instead (:mod:`.sweep_curves`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import Options, make_meta, new_figure, save_png
from cdyn.engine.figures.sweep_columns import (
    MAP_COLOURS,
    NONE_FOUND,
    VERDICT_ORDER,
    column,
)
from cdyn.engine.figures.sweep_curves import sweep_curves

_STATUS_COLOURS = {"ok": "tab:green", "failed": "black"}
#: Fraction of a grid cell a point's square fills, its side's bounds (points), and the
#: share of the figure the axes take (the legend stands right of them).
CELL_FILL, MIN_SQUARE_SIDE, MAX_SQUARE_SIDE, AXES_FRACTION = 0.45, 3.5, 60.0, 0.6
#: Most points whose stripes carry their set counts as text (beyond, it is unreadable).
MAX_LABELLED_POINTS = 120


def verdict_counts(summary: dict, i: int) -> dict[str, int]:
    """The number of equilibrium sets of each verdict at task ``i`` (verdicts with none
    left out), most stable first."""
    out = {}
    for verdict in VERDICT_ORDER:
        counts = summary["verdicts"].get(verdict)
        if counts is not None and np.isfinite(counts[i]) and counts[i] > 0:
            out[verdict] = int(counts[i])
    return out


def stripe_marker(slot: int, slots: int):
    """Stripe ``slot`` of ``slots`` of a square marker (a matplotlib Path, left to right).

    Every stripe spans the square's full height, so matplotlib scales all of them alike
    (a custom marker is normalised by its largest vertex coordinate, here 0.5).
    """
    from matplotlib.path import Path as MPath

    left, right = -0.5 + slot / slots, -0.5 + (slot + 1) / slots
    return MPath([(left, -0.5), (right, -0.5), (right, 0.5), (left, 0.5), (left, -0.5)],
                 closed=True)


def _draw_verdicts(ax, summary: dict, x: np.ndarray, y: np.ndarray, ok: np.ndarray,
                   size: float, measured: dict) -> tuple[list, list[str]]:
    """One square per point, split into a stripe per verdict present; returns the legend
    entries (handles, labels)."""
    from matplotlib.lines import Line2D

    glyphs: dict[tuple[str, int, int], list[int]] = {}
    points = []
    for i in np.flatnonzero(ok):
        counts = verdict_counts(summary, i)
        points.append({"x": float(x[i]), "y": float(y[i]), "verdicts": counts})
        present = list(counts) or [NONE_FOUND]
        for slot, verdict in enumerate(present):
            glyphs.setdefault((verdict, slot, len(present)), []).append(i)
    label = len(points) <= MAX_LABELLED_POINTS
    for (verdict, slot, slots), rows in glyphs.items():
        ax.scatter(x[rows], y[rows], s=size * 1.3, marker=stripe_marker(slot, slots),
                   color=MAP_COLOURS[verdict], edgecolors="white", linewidths=0.5,
                   gid=f"verdict {verdict} slot {slot} of {slots}")
    if label:
        _count_labels(ax, points, size)
    handles, names = [], []
    for verdict in (*VERDICT_ORDER, NONE_FOUND):
        n = sum(1 for p in points if (verdict in p["verdicts"]) or
                (verdict == NONE_FOUND and not p["verdicts"]))
        if n:
            handles.append(Line2D([], [], ls="", marker="s", ms=9,
                                  color=MAP_COLOURS[verdict]))
            names.append(f"{verdict}: at {n} point(s)")
            measured[verdict] = n
    measured["points"] = points
    return handles, names


def _count_labels(ax, points: list[dict], size: float) -> None:
    """The number of sets of each verdict, in its stripe (offset in points)."""
    side = np.sqrt(size * 1.3)  # the square's side in points (scatter sizes are areas)
    for p in points:
        present = list(p["verdicts"])
        for slot, verdict in enumerate(present):
            dx = (-0.5 + (slot + 0.5) / len(present)) * side
            ax.annotate(str(p["verdicts"][verdict]), (p["x"], p["y"]), xytext=(dx, 0),
                        textcoords="offset points", ha="center", va="center",
                        fontsize=7 if len(present) < 3 else 6, color="white",
                        fontweight="bold")


def stability_map(inputs: list[Path], output: Path, options: dict[str, str]) -> str:
    """Stability map over two swept parameters, or curves over one (input: a sweep
    folder or its summary.h5)."""
    plot = "stability-map"
    opts = Options(plot, options, {"x": "", "y": "", "metric": "", "log": ""})
    summary = _one_summary(plot, inputs)
    swept = [k for k in _json_list(summary["attrs"].get("swept", "[]"))
             if k in summary["inputs"]] or list(summary["inputs"])
    x_name = opts.text("x") or (swept[0] if swept else "")
    y_name = opts.text("y") or (swept[1] if len(swept) > 1 else "")
    if x_name and not y_name and len(swept) == 1:
        return sweep_curves(summary, x_name, opts, output)
    if not x_name or not y_name:
        raise UsageError(f"plot {plot}: the sweep varies {len(swept)} input(s) "
                         f"({', '.join(swept) or 'none'}); a map needs two (--option x=NAME "
                         "--option y=NAME)")
    x, y = column(summary, x_name, plot), column(summary, y_name, plot)
    status = summary["status"]
    failed = status == "failed"
    kind = str(summary["attrs"].get("task", "run"))
    metric = opts.text("metric")
    log_axes = {a.strip() for a in opts.text("log").split(",") if a.strip()}
    if log_axes - {"x", "y", "metric"}:
        raise UsageError(f"plot {plot}: option log: expected a comma list of x, y, metric")
    fig = new_figure((8.5, 6.0), layout="constrained")
    ax = fig.add_subplot()
    ok = ~failed
    size = _marker_area(ax, x, y)
    measured: dict = {"n_points": int(len(x)), "n_failed": int(failed.sum())}
    legend: tuple[list, list[str]] = ([], [])
    if metric:
        values = column(summary, metric, plot)
        norm = None
        finite = np.isfinite(values) & ok
        if "metric" in log_axes:
            from matplotlib.colors import LogNorm

            positive = finite & (values > 0)
            if not positive.any():
                raise UsageError(f"plot {plot}: log colour scale needs positive values of "
                                 f"{metric}")
            norm = LogNorm(values[positive].min(), values[positive].max())
            finite = positive
        art = ax.scatter(x[finite], y[finite], c=values[finite], s=size, marker="s",
                         cmap="viridis", norm=norm)
        fig.colorbar(art, ax=ax, label=metric)
        measured[metric] = {"min": float(np.nanmin(values[finite])) if finite.any() else None,
                            "max": float(np.nanmax(values[finite])) if finite.any() else None}
        what = f"coloured by {metric}"
    elif kind == "equilibria":
        legend = _draw_verdicts(ax, summary, x, y, ok, size, measured)
        what = ("split into one stripe per verdict of `cdyn equilibria` present at each "
                "point (the number of sets in it)")
    else:
        what = "coloured by run status"
        sel = (status == "ok") & ok
        if sel.any():
            ax.scatter(x[sel], y[sel], s=size, marker="s", color=_STATUS_COLOURS["ok"],
                       label=f"ok ({int(sel.sum())})")
            measured["ok"] = int(sel.sum())
    if failed.any():
        ax.scatter(x[failed], y[failed], s=size * 0.6, marker="x", color="black",
                   label=f"failed ({int(failed.sum())})")
    if "x" in log_axes:
        ax.set_xscale("log")
    if "y" in log_axes:
        ax.set_yscale("log")
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    if not metric or failed.any():
        _outside_legend(ax, legend)
    spec = str(summary["attrs"].get("spec_name", ""))
    title = f"{spec}: {kind} sweep over ({x_name}, {y_name})"
    ax.set_title(title, fontsize=11)
    caption = (f"stability map of {spec} over ({x_name}, {y_name}), {len(x)} points, "
               f"{int(failed.sum())} failed, {what}")
    save_png(fig, output, plot, make_meta(
        plot, title, caption, f"one square per sweep task at its ({x_name}, {y_name}), {what}",
        "", measured, [str(summary["path"])]))
    return caption


def _marker_area(ax, x: np.ndarray, y: np.ndarray) -> float:
    """A square's area (points^2) that fills about half a grid cell, with margins that
    keep the edge squares inside the axes."""
    fig = ax.get_figure()
    width, height = (np.array(fig.get_size_inches()) * AXES_FRACTION * 72.0)
    nx, ny = (len(np.unique(v[np.isfinite(v)])) for v in (x, y))
    side = min(CELL_FILL * width / max(nx, 1), CELL_FILL * height / max(ny, 1),
               MAX_SQUARE_SIDE)
    ax.margins(x=min(0.5, 0.5 / max(nx - 1, 1)) if nx > 1 else 0.05,
               y=min(0.5, 0.5 / max(ny - 1, 1)) if ny > 1 else 0.05)
    return max(MIN_SQUARE_SIDE, side) ** 2


def _one_summary(plot: str, inputs: list[Path]) -> dict:
    from cdyn.engine.batch.summary import read_summary

    if len(inputs) != 1:
        raise UsageError(f"plot {plot}: expected one sweep folder (or summary.h5), got "
                         f"{len(inputs)} inputs")
    return read_summary(inputs[0])


def _outside_legend(ax, first: tuple[list, list[str]]) -> None:
    """The legend right of the axes (inside, it covered points of the map), with the
    entries ``first`` (handles, labels) before those of the labelled artists."""
    handles, names = ax.get_legend_handles_labels()
    handles, names = [*first[0], *handles], [*first[1], *names]
    if handles:
        ax.legend(handles, names, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  borderaxespad=0.0, fontsize=8)


def _json_list(text) -> list:
    import json

    try:
        value = json.loads(text)
    except (TypeError, ValueError):
        return []
    return value if isinstance(value, list) else []
