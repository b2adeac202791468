"""Panels of the generic run plots (`cdyn plot RESULT.h5`): one function per kind of axes.

Every panel draws one or more runs (:class:`~cdyn.engine.figures._common.Run`) on given
axes. Colour names the quantity (a coordinate, a residual kind, an invariant), the line
style names the file, so an overlay of formulations reads as "same colour, other dash".
Long runs are thinned to an envelope (the minimum and maximum of each bucket of samples),
so a peak is never lost and a million-sample run draws as fast as a short one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdyn.engine.figures._common import Run
from cdyn.engine.io.units import ratio

#: Samples drawn per line at most; beyond, each bucket keeps its minimum and maximum.
MAX_POINTS = 20000
#: Line styles of overlaid files, in input order.
FILE_STYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 3)))
#: Residual kinds: the dataset, its symbol, its colour.
RESIDUALS = (("holonomic", r"$|\phi|$", "tab:blue"),
             ("holonomic_rate", r"$|\dot\phi|$", "tab:orange"),
             ("nonholonomic", r"$|\psi|$", "tab:green"))
#: Colours of the invariants' drift (after the residuals' three).
INVARIANT_COLOURS = ("tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                     "tab:cyan", "tab:gray", "navy")
#: A value below this fraction of a series' peak is zero at the panel's scale: left out
#: (a gap in the line; log axes cannot show 0).
ZERO_FRACTION = 1e-20
#: Up to this many quantities a panel names each in its legend (the colour cycle's length:
#: beyond it colours repeat, and a legend of 40 entries covers the panel it explains).
LEGEND_MAX = 10
#: Beyond LEGEND_MAX the colour runs along the coordinate order through this colour map and
#: the legend names the first, middle and last quantity (an indexed family: x1 ... yN).
SEQUENCE_CMAP = "viridis"
#: Two curves within this fraction of the panel's range of each other everywhere are one
#: line on the page: the later one is drawn dashed on top and its legend entry says which
#: it covers (a stiff spring's two ends), so no listed quantity is invisible.
COINCIDE_FRACTION = 2e-3
#: The dash of a curve drawn on an earlier one.
COVER_STYLE = (0, (4, 3))
#: Open markers telling apart the quantities of one panel whose curves lie on each other
#: (an angular momentum's drift and the energy's, both at rounding level): each curve
#: shows its own marker, so none is hidden under another.
QUANTITY_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")
#: Markers along one curve: one every 1/MARKS_PER_CURVE of its length on the page.
MARKS_PER_CURVE = 12
#: The drift is taken relative to max(|I(0)|, DRIFT_SCALE_MIN), as the run's
#: max_rel_drift_<name> metric is: the same number as the title block's.
DRIFT_SCALE_MIN = 1.0


@dataclass
class Trace:
    """How one run is drawn: its line style and its legend label."""

    run: Run
    style: object
    label: str


def colour(i: int) -> str:
    """The colour of the i-th quantity of a panel."""
    return f"C{i % 10}"


def quantity_marks(k: int, count: int) -> dict:
    """Line keywords of the k-th of ``count`` quantities that share a panel: its open
    marker every 1/MARKS_PER_CURVE of the curve's length, shifted by k/count of that
    step, so that curves on top of each other show their markers side by side."""
    step = 1.0 / MARKS_PER_CURVE
    return {"marker": QUANTITY_MARKERS[k % len(QUANTITY_MARKERS)],
            "markevery": (step * k / max(count, 1), step), "ms": 5,
            "markerfacecolor": "none", "markeredgewidth": 1.1}


def thin(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """(t, y) with at most about ``max_points`` samples: each bucket of samples keeps its
    minimum and maximum (in time order), so the drawn envelope is the data's. NaN samples
    (gaps) are kept out of the extremes."""
    n = len(t)
    if n <= max_points:
        return t, y
    size = -(-n // (max_points // 2))  # samples per bucket
    whole = n // size * size
    blocks = [np.arange(whole).reshape(-1, size)]
    rest = np.arange(whole, n)
    picks = []
    for idx in blocks + ([rest[None, :]] if rest.size else []):
        vals = y[idx]
        finite = np.isfinite(vals)
        low = np.where(finite, vals, np.inf).argmin(axis=1)
        high = np.where(finite, vals, -np.inf).argmax(axis=1)
        rows = np.arange(len(idx))
        picks += [idx[rows, low], idx[rows, high]]
    keep = np.unique(np.concatenate(picks))
    return t[keep], y[keep]


def log_ready(values: np.ndarray) -> tuple[np.ndarray, bool]:
    """``values`` (>= 0) ready for a log axis: zeros (and values below ZERO_FRACTION of
    the peak, zero at this scale) become NaN, a gap in the line (a log axis has no 0; a
    floor would draw every exact zero as a spike). Returns the array and whether any value
    is positive (an all-zero series is not drawn)."""
    values = np.asarray(values, dtype=float)
    finite = values[np.isfinite(values)]
    peak = float(finite.max()) if finite.size else 0.0
    if not peak > 0:
        return values, False
    return np.where(values > peak * ZERO_FRACTION, values, np.nan), True


def log_series(ax, t, values, col, style, raw: bool = True,
               marks: dict | None = None) -> bool:
    """|v(t)| drawn thin and light (``raw``; left out of overlays, where it would hide the
    comparison), its running maximum (what the growth exponent is fitted to) bold on top,
    with ``marks`` (:func:`quantity_marks`) when given; False when the series is exactly
    zero (nothing drawn)."""
    y, positive = log_ready(values)
    if not positive:
        return False
    running = np.fmax.accumulate(np.where(np.isfinite(y), y, 0.0))
    if raw:
        ax.semilogy(*thin(t, y), color=col, ls=style, lw=0.6, alpha=0.35)
    ax.semilogy(*thin(t, np.where(running > 0, running, np.nan)), color=col, ls=style,
                lw=1.6, **(marks or {}))
    return True


def shared_marks(k: int, count: int) -> dict:
    """:func:`quantity_marks` when a panel has several quantities, else none (a lone
    curve hides nothing)."""
    return quantity_marks(k, count) if count > 1 else {}


def common_units(traces: list[Trace]) -> dict[str, str]:
    """The units (``t``, coordinates) every overlaid file names alike (a unit two files
    name differently is left out: one axis has one unit)."""
    first = traces[0].run.units if traces else {}
    return {k: u for k, u in first.items() if all(tr.run.units.get(k) == u for tr in traces)}


def unit_of(units: dict[str, str], name: str, velocity: bool = False) -> str | None:
    """A coordinate's unit, or its velocity's (coordinate unit / time unit); None when
    the files do not name it."""
    unit = units.get(name)
    if not velocity or unit is None:
        return unit
    return ratio(unit, units["t"]) if "t" in units else None


def with_unit(label: str, unit: str | None) -> str:
    """``x [m]``: an axis or legend label with its unit, when known."""
    return f"{label} [{unit}]" if unit else label


def time_panel(ax, traces: list[Trace], names: list[str], velocities: bool) -> None:
    """Chosen coordinates (or their velocities) against t, each with its unit when the
    files name it (the axis label too, when the drawn ones share one).

    Up to :data:`LEGEND_MAX` quantities each has a colour and a legend entry, a curve that
    covers an earlier one (:func:`coincident`) dashed; more are coloured along their order
    (:func:`sequence_colours`) and the legend names the first, middle and last."""
    series = [[tr.run.vel(n) if velocities else tr.run.coord(n) for n in names]
              for tr in traces]
    many = len(names) > LEGEND_MAX
    colours = sequence_colours(len(names)) if many else [colour(i) for i in range(len(names))]
    covers = {} if many or not series else coincident(series[0])
    dash = len(traces) == 1  # an overlay's dashes name its files
    # A covering curve is dashed (one file) and carries markers (also in an overlay,
    # where the dashes name the files and it would otherwise hide the one it covers).
    marks = {i: quantity_marks(1 + list(covers).index(i), len(covers) + 1) for i in covers}
    for tr, ys in zip(traces, series, strict=True):
        for i, y in enumerate(ys):
            ax.plot(*thin(tr.run.t, y), color=colours[i], lw=0.9 if many else 1.2,
                    ls=COVER_STYLE if dash and i in covers else tr.style,
                    **marks.get(i, {}))
    units = common_units(traces)
    drawn = {unit_of(units, n, velocities) for n in names}
    ax.set_ylabel(with_unit("velocities $\\dot q$" if velocities else "coordinates $q$",
                            drawn.pop() if len(drawn) == 1 else None))
    labels = [with_unit(f"{n}_dot" if velocities else n, unit_of(units, n, velocities))
              for n in names]
    if many:
        sequence_legend(ax, labels, colours)
        return
    quantity_legend(ax, [(label + (f" (on {labels[covers[i]]})" if i in covers else ""),
                          colours[i], COVER_STYLE if dash and i in covers else "-",
                          marks.get(i, {}))
                         for i, label in enumerate(labels)])


def coincident(series: list[np.ndarray]) -> dict[int, int]:
    """Which curves lie on an earlier one: index -> the earlier index, for curves within
    :data:`COINCIDE_FRACTION` of the range of all of them at every sample."""
    stacked = np.asarray(series, dtype=float)
    if stacked.size == 0 or not np.isfinite(stacked).any():
        return {}
    span = float(np.nanmax(stacked) - np.nanmin(stacked))
    tolerance = COINCIDE_FRACTION * span if span > 0 else 0.0
    covers = {}
    for i in range(1, len(series)):
        for j in range(i):
            if j not in covers and np.nanmax(np.abs(stacked[i] - stacked[j])) <= tolerance:
                covers[i] = j
                break
    return covers


def sequence_colours(count: int) -> list:
    """``count`` colours along :data:`SEQUENCE_CMAP` (dark first), one per quantity."""
    from matplotlib import colormaps

    cmap = colormaps[SEQUENCE_CMAP]
    return [cmap(0.9 * k / max(count - 1, 1)) for k in range(count)]


def sequence_legend(ax, labels: list[str], colours: list) -> None:
    """The legend of many quantities coloured in order: the first, middle and last."""
    picks = sorted({0, len(labels) // 2, len(labels) - 1})
    quantity_legend(ax, [(labels[k], colours[k]) for k in picks],
                    title=f"{len(labels)} curves, colour in order")


def invariant_panel(ax, traces: list[Trace], names: list[str]) -> None:
    """Chosen invariants against t."""
    for tr in traces:
        for i, name in enumerate(names):
            y = invariant(tr.run, name)
            ax.plot(*thin(tr.run.t, y), color=INVARIANT_COLOURS[i % len(INVARIANT_COLOURS)],
                    ls=tr.style, lw=1.2, **shared_marks(i, len(names)))
    ax.set_ylabel("invariants $I$")
    quantity_legend(ax, [(n, INVARIANT_COLOURS[i % len(INVARIANT_COLOURS)], "-",
                          shared_marks(i, len(names))) for i, n in enumerate(names)])


def residual_panel(ax, traces: list[Trace]) -> None:
    """max_i |phi_i|, max_i |d/dt phi_i| and max_i |psi_i| against t on a log axis, the
    legend giving each kind's growth exponent (from the run's metrics)."""
    entries, drawn, exact = [], False, []
    kinds = [key for key, *_ in RESIDUALS if any(
        residual(tr.run, key) is not None and residual(tr.run, key).shape[1]
        for tr in traces)]
    # Each kind its marker: |phi| and |psi| both at rounding level lie on each other.
    marks = {key: shared_marks(k, len(kinds)) for k, key in enumerate(kinds)}
    for tr in traces:
        for key, symbol, col in RESIDUALS:
            arr = residual(tr.run, key)
            if arr is None or not arr.shape[1]:
                continue
            label = symbol + growth_text(tr.run, key)
            if not log_series(ax, tr.run.t, np.max(np.abs(arr), axis=1), col, tr.style,
                              raw=len(traces) == 1, marks=marks[key]):
                exact.append(symbol)
                continue
            drawn = True
            if len(traces) == 1:
                entries.append((label, col, "-", marks[key]))
    if len(traces) > 1:
        entries = [(sym, col, "-", marks[key]) for key, sym, col in RESIDUALS
                   if key in kinds]
    ax.set_ylabel("constraint residual (max over constraints)")
    if not drawn:
        empty_note(ax, ("exactly zero: " + ", ".join(dict.fromkeys(exact))) if exact
                   else "no constraints")
        return
    quantity_legend(ax, entries)
    file_legend(ax, traces)
    exact_note(ax, exact, "exactly zero")


def drift_panel(ax, traces: list[Trace], names: list[str]) -> None:
    """|I(t) - I(0)| / max(|I(0)|, 1) of each invariant against t on a log axis, the
    legend giving each drift's growth exponent."""
    entries, drawn, exact = [], False, []
    for tr in traces:
        for i, name in enumerate(names):
            col = INVARIANT_COLOURS[i % len(INVARIANT_COLOURS)]
            values = invariant(tr.run, name)
            scale = max(abs(float(values[0])), DRIFT_SCALE_MIN)
            # Drifts at rounding level (L_z's and the energy's) lie on each other: each
            # invariant its marker, so neither hides the other.
            marks = shared_marks(i, len(names))
            if not log_series(ax, tr.run.t, np.abs(values - values[0]) / scale, col,
                              tr.style, raw=len(traces) == 1, marks=marks):
                exact.append(name)
                continue
            drawn = True
            if len(traces) == 1:
                entries.append((name + growth_text(tr.run, f"drift_{name}"), col, "-",
                                marks))
    if len(traces) > 1:
        entries = [(n, INVARIANT_COLOURS[i % len(INVARIANT_COLOURS)], "-",
                    shared_marks(i, len(names))) for i, n in enumerate(names)]
    ax.set_ylabel(r"drift $|I - I(0)|\,/\,\max(|I(0)|, 1)$")
    if not names:
        empty_note(ax, "no invariants in the spec")
        return
    if not drawn:
        empty_note(ax, "no drift: " + ", ".join(dict.fromkeys(exact)) + " exactly constant")
        return
    quantity_legend(ax, entries)
    file_legend(ax, traces)
    exact_note(ax, exact, "exactly constant")


def phase_panel(ax, traces: list[Trace], name: str, i: int) -> None:
    """q_i against q_dot_i, with the start (circle) and the end (square) marked."""
    for tr in traces:
        x, y = tr.run.coord(name), tr.run.vel(name)
        ax.plot(*thin(x, y), color=colour(i), ls=tr.style, lw=1.0)
        ax.plot(x[0], y[0], "o", color=colour(i), ms=5, mec="k", mew=0.6)
        ax.plot(x[-1], y[-1], "s", color=colour(i), ms=5, mec="k", mew=0.6)
    units = common_units(traces)
    ax.set_xlabel(with_unit(name, unit_of(units, name)))
    ax.set_ylabel(with_unit(f"{name}_dot", unit_of(units, name, velocity=True)))


def path_panel(ax, traces: list[Trace], names: list[str], equal: bool) -> None:
    """The path in configuration space: two or three coordinates against each other,
    start (circle) and end (square) marked."""
    for k, tr in enumerate(traces):
        xs = [tr.run.coord(n) for n in names]
        col = colour(k)
        ax.plot(*xs, color=col, ls=tr.style, lw=1.0)
        for index, marker in ((0, "o"), (-1, "s")):
            point = [[x[index]] for x in xs]
            kw = {"depthshade": False} if len(names) == 3 else {}
            ax.scatter(*point, marker=marker, color=col, s=40, edgecolors="k",
                       linewidths=0.6, zorder=5, **kw)
    pad = {"labelpad": 12} if len(names) == 3 else {}
    units = common_units(traces)
    labels = [with_unit(n, unit_of(units, n)) for n in names]
    ax.set_xlabel(labels[0], **pad)
    ax.set_ylabel(labels[1], **pad)
    if len(names) == 3:
        ax.set_zlabel(labels[2], **pad)
    ax.text2D(0.01, 0.01, "circle: start, square: end", transform=ax.transAxes, fontsize=8,
              color="0.3") if len(names) == 3 else ax.text(
        0.01, 0.01, "circle: start, square: end", transform=ax.transAxes, fontsize=8,
        color="0.3")
    if equal:
        ax.set_aspect("equal", adjustable="datalim") if len(names) == 2 else \
            ax.set_box_aspect([np.ptp(np.concatenate([t.run.coord(n) for t in traces]))
                               or 1.0 for n in names])


def has_residuals(run: Run) -> bool:
    """Whether the run has a constraint (a residual column of any kind)."""
    return any(residual(run, key) is not None and residual(run, key).shape[1]
               for key, *_ in RESIDUALS)


def residual(run: Run, key: str) -> np.ndarray | None:
    return {"holonomic": run.holonomic, "holonomic_rate": run.holonomic_rate,
            "nonholonomic": run.nonholonomic}[key]


def invariant(run: Run, name: str) -> np.ndarray:
    from cdyn.engine.errors import UsageError

    try:
        return np.asarray(run.invariants[name], dtype=float)
    except KeyError:
        raise UsageError(f"{run.path}: no invariant '{name}' (has: "
                         f"{', '.join(run.invariants) or 'none'})") from None


def growth_text(run: Run, key: str) -> str:
    """" (k = 0.77)": the growth exponent of running max |v| ~ (t - t0)^k, when fitted."""
    k = run.metrics.get(f"growth_exponent_{key}")
    return "" if k is None or not np.isfinite(float(k)) else f"  ($k$ = {exponent(k)})"


def exponent(k) -> str:
    """A growth exponent to two decimals (never "-0.00")."""
    return f"{float(k):.2f}".replace("-0.00", "0.00")


def quantity_legend(ax, entries: list[tuple], title: str | None = None) -> None:
    """A legend of colours (one per quantity, ``(label, colour)``, ``(label, colour,
    line style)`` or ``(label, colour, line style, marks)`` with the curve's
    :func:`quantity_marks`), in columns when there are many."""
    from matplotlib.lines import Line2D

    if not entries:
        return
    handles = []
    for e in entries:
        marks = {k: v for k, v in (e[3] if len(e) > 3 else {}).items() if k != "markevery"}
        handles.append(Line2D([], [], color=e[1], lw=1.6, ls=e[2] if len(e) > 2 else "-",
                              **marks))
    ax.legend(handles, [e[0] for e in entries], fontsize=8, loc="best",
              ncol=1 + (len(entries) - 1) // 6, framealpha=0.85, title=title,
              title_fontsize=8)


def file_legend(ax, traces: list[Trace], title: str = "running max of") -> None:
    """For an overlay, a second legend: the line style of each file (on log panels, whose
    bold lines are running maxima, titled so)."""
    from matplotlib.lines import Line2D

    if len(traces) < 2:
        return
    first = ax.get_legend()
    handles = [Line2D([], [], color="0.2", ls=tr.style, lw=1.6) for tr in traces]
    ax.legend(handles, [tr.label for tr in traces], fontsize=8, loc="lower right",
              framealpha=0.85, title=title, title_fontsize=8)
    if first is not None:  # the quantities' legend stays, out of the files' corner
        first.set_loc("center right")
        ax.add_artist(first)


def exact_note(ax, names: list[str], what: str) -> None:
    """A note in the corner naming the series that are exactly zero or constant."""
    if names:
        ax.text(0.01, 0.02, f"{what}: " + ", ".join(dict.fromkeys(names)),
                transform=ax.transAxes, fontsize=8, color="0.3")


def empty_note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            fontsize=10, color="0.35")
    ax.set_yticks([])
