"""Plots of any run result: `cdyn plot RESULT.h5 [MORE.h5 ...] -o FIGURE.(png|svg|pdf)`.

The plot ``run`` (what a result file standing where a plot name would stand draws) has
these views, chosen with ``--option view=...``:

- ``overview`` (default): coordinates and velocities against t, the constraint residuals
  and the invariants' drift on log axes with their growth exponents (without constraints:
  the first coordinate's phase portrait; without invariants: the path of the first two
  coordinates that share an axis);
  with an energy balance in the file (a `potential` or `kinetic_energy`), a row of the
  energy E with E(t0) + W and of |B| on a log axis;
- ``timeseries``: chosen coordinates, velocities and invariants against t (in both,
  coordinates of different units, or without units of scales an order of magnitude
  apart, are drawn on separate axes: :mod:`.coordinate_groups`);
- ``phase``: q_i against q_dot_i for chosen coordinates;
- ``path``: the path in configuration space, two or three chosen coordinates (3-D);
- ``residuals``: the residual, drift (and balance) panels of the overview, larger;
- ``sensitivity`` and ``fit`` (the default of a `cdyn fit -o` file): the sensitivities of
  a ``--sensitivities`` run, the data and fit of a fit (:mod:`.sensitivity_plots`).

The events of a run (a spec's `events`) are marked on every time axis of every view: a
thin vertical line at each event's time in the file's line style, grey for a recorded
event and red for the stop that ended the run; the title block counts them.

Several files are overlaid (one line style each): formulations, methods or tolerances
compared. A title block names the spec, the status, formulation, method, backend and
tolerances, and the measured max |phi|, |psi|, drifts and growth exponents, so the figure
goes into a report as it is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures import energy_panels, sensitivity_plots
from cdyn.engine.figures import run_panels as panels
from cdyn.engine.figures._common import (
    Options,
    Run,
    load_run,
    make_meta,
    new_figure,
    shown_path,
)
from cdyn.engine.figures.coordinate_groups import coordinate_groups
from cdyn.engine.figures.output import save_figure
from cdyn.engine.io.records import read_root_attrs

PLOT = "run"
VIEWS = ("overview", "timeseries", "phase", "path", "residuals", "sensitivity", "fit")
OPTIONS = {"view": "overview", "coordinates": "", "velocities": "", "invariants": "",
           "labels": "", "title": "", "aspect": "auto"}
#: Other cdyn files, each with what draws it (a clear message instead of "not a run").
OTHER_FORMATS = {
    "cdyn.sweep": "a sweep summary: draw it with `cdyn plot stability-map`, or plot one "
                  "of the sweep's task-*.h5 files",
    "cdyn.equilibria": "an equilibria document: `cdyn plot FILE -o FIG.png` (the plot "
                       "equilibria) draws its sets",
    "cdyn.checkpoint": "a checkpoint (a restart file, not a result): finish the run with "
                       "`cdyn run --resume`",
    "cdyn.workprecision": "a work-precision table: `cdyn workprecision --plot` draws it",
}
#: A 2-D path is drawn with equal axes when its coordinate ranges differ by less than
#: this factor (lengths of one system); otherwise each axis is scaled to its data.
EQUAL_ASPECT_RATIO = 5.0
#: The colour of an event's mark on the time axes, by its kind (another kind: grey).
EVENT_COLOURS = {"record": "0.45", "stop": "tab:red"}
#: Line width and opacity of the event marks (behind the curves, visible through them).
EVENT_LINE_WIDTH, EVENT_ALPHA = 0.8, 0.55
#: Inches of one panel row and of one title line.
ROW_HEIGHT, TITLE_LINE = 3.0, 0.22
FIG_WIDTH = 11.0


def run_plot(inputs: list[Path], output: Path, options: dict[str, str]) -> str:
    """Overview and views of any `cdyn run` result (overlay several files)."""
    opts = Options(PLOT, options, OPTIONS)
    view = opts.text("view")
    if "view" not in options and _is_fit(inputs[0]):
        view = "fit"  # a `cdyn fit -o` file: its data, fit and residuals
    if view not in VIEWS:
        raise UsageError(f"plot {PLOT}: option view: expected one of {', '.join(VIEWS)}, "
                         f"got '{view}'")
    runs = [_load(path) for path in inputs]
    if len(runs) > len(panels.FILE_STYLES):
        raise UsageError(f"plot {PLOT}: at most {len(panels.FILE_STYLES)} files can be "
                         f"overlaid, got {len(runs)}")
    traces = _traces(runs, opts)
    title = _title_lines(traces, opts.text("title"))
    draw = {"overview": _overview, "timeseries": _timeseries, "phase": _phase,
            "path": _path, "residuals": _residuals, "sensitivity": _sensitivity,
            "fit": _fit}[view]
    fig, top = draw(traces, opts, len(title))
    _title_block(top, title)
    caption = f"{view} of {', '.join(shown_path(str(r.path)) for r in runs)}"
    meta = make_meta(PLOT, title[0], caption, f"{view} of {len(runs)} run(s)", "",
                     {"status": [r.status for r in runs],
                      **({"events": [None if r.events is None else len(r.events["t"])
                                     for r in runs]}
                         if any(r.events is not None for r in runs) else {}),
                      **{k: [r.metrics.get(k) for r in runs] for k in _metric_keys(runs)}},
                     [r.describe() for r in runs])
    save_figure(fig, output, PLOT, meta)
    return caption


def _is_fit(path: Path) -> bool:
    attrs = read_root_attrs(Path(path), ["fit"]) or {}
    return bool(attrs.get("fit"))


def _sensitivity(traces, opts: Options, title_lines: int):
    return sensitivity_plots.sensitivity_view(traces, _coordinates(traces, opts), _figure,
                                              _time_axes, title_lines, PLOT)


def _fit(traces, opts: Options, title_lines: int):
    return sensitivity_plots.fit_view(traces, _figure, _time_axes, title_lines, PLOT)


def _load(path: Path) -> Run:
    attrs = read_root_attrs(Path(path), ["format"]) or {}
    fmt = str(attrs.get("format", ""))
    if fmt in OTHER_FORMATS:
        raise UsageError(f"plot {PLOT}: {path} is {OTHER_FORMATS[fmt]}")
    return load_run(Path(path), PLOT)


def _traces(runs: list[Run], opts: Options) -> list[panels.Trace]:
    labels = _names(opts, "labels", [])
    if labels and len(labels) != len(runs):
        raise UsageError(f"plot {PLOT}: option labels: {len(labels)} labels for "
                         f"{len(runs)} files")
    if not labels:
        labels = [f"{r.path.name}: {r.formulation}, {r.solver.get('method', '?')}"
                  for r in runs]
    return [panels.Trace(r, panels.FILE_STYLES[i], labels[i]) for i, r in enumerate(runs)]


def _names(opts: Options, key: str, default: list[str]) -> list[str]:
    """A comma-separated option: the names given, ``none`` for none, or ``default``."""
    raw = opts.text(key).strip()
    if not raw or raw == "all":
        return list(default)
    if raw == "none":
        return []
    return [n.strip() for n in raw.split(",") if n.strip()]


def _coordinates(traces, opts: Options, key: str = "coordinates") -> list[str]:
    names = _names(opts, key, traces[0].run.names)
    for tr in traces:
        for name in names:
            tr.run.coord(name)  # refuses a name the run does not have, naming the file
    return names


def _invariants(traces, opts: Options) -> list[str]:
    names = _names(opts, "invariants", list(traces[0].run.invariants))
    for tr in traces:
        for name in names:
            panels.invariant(tr.run, name)
    return names


def _figure(rows: int, cols: int, title_lines: int, projection=None, height=ROW_HEIGHT):
    fig = new_figure(figsize=(FIG_WIDTH, rows * height + title_lines * TITLE_LINE + 0.4),
                     layout="constrained")
    top, body = fig.subfigures(2, 1, height_ratios=[title_lines * TITLE_LINE + 0.25,
                                                    rows * height])
    kw = {"subplot_kw": {"projection": projection}} if projection else {}
    axes = body.subplots(rows, cols, squeeze=False, **kw)
    return fig, top, axes


def _time_axes(axes, traces) -> None:
    first = axes[0]
    t_label = panels.with_unit("t", panels.common_units(traces).get("t"))
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.grid(True, which="minor", axis="y", alpha=0.1)
        if ax is not first:
            ax.sharex(first)
        ax.set_xlabel(t_label)
        event_marks(ax, traces)


def event_marks(ax, traces) -> None:
    """A vertical line at each event of each run (see the module), spanning the axes'
    height whatever its data limits."""
    for tr in traces:
        events = tr.run.events
        if not events or not len(events["t"]):
            continue
        kinds = np.array(events["kind"], dtype=object)
        for kind in dict.fromkeys(events["kind"]):
            ax.vlines(events["t"][kinds == kind], 0, 1, transform=ax.get_xaxis_transform(),
                      colors=EVENT_COLOURS.get(kind, EVENT_COLOURS["record"]),
                      linestyles=tr.style, linewidth=EVENT_LINE_WIDTH, alpha=EVENT_ALPHA,
                      zorder=0.5, label="_events")


def _overview(traces, opts: Options, title_lines: int):
    names = _coordinates(traces, opts)
    velocities = (_coordinates(traces, opts, "velocities") if opts.text("velocities")
                  else names)
    invariants = _invariants(traces, opts)
    energy = energy_panels.has_energy(traces)
    # Each panel: (draw it on the axes, whether its x axis is t), or None for an empty
    # place; two per row. Coordinates of other units or scales get rows of their own.
    cells: list = []
    groups = coordinate_groups(traces, names)
    vgroups = groups if velocities == names else coordinate_groups(traces, velocities,
                                                                    velocities=True)
    for k in range(max(len(groups), len(vgroups), 1)):
        cells += [_time_cell(traces, groups, k, False), _time_cell(traces, vgroups, k, True)]
    if any(panels.has_residuals(tr.run) for tr in traces) or not names:
        cells.append((lambda ax: panels.residual_panel(ax, traces), True))
    else:
        cells.append((lambda ax: _phase_cell(ax, traces, names[0]), False))
    if invariants or len(names) < 2:
        cells.append((lambda ax: panels.drift_panel(ax, traces, invariants), True))
    else:
        # No invariant to watch: the path in the plane of the first two coordinates that
        # share an axis (x, y of a turntable, not its angle against x).
        plane = next((g[:2] for g in groups if len(g) >= 2), names[:2])
        cells.append((lambda ax: _path_cell(ax, traces, plane), False))
    if energy:
        # A damped or driven run has no conserved energy to drift: its energy balance
        # (and the energy with what the work accounts for) is what shows its error.
        cells += [(lambda ax: energy_panels.energy_panel(ax, traces), True),
                  (lambda ax: energy_panels.balance_panel(ax, traces), True)]
    fig, top, axes = _figure(-(-len(cells) // 2), 2, title_lines)
    timed = []
    for k, ax in enumerate(axes.ravel()):
        if k >= len(cells) or cells[k] is None:
            ax.set_axis_off()
            continue
        draw, is_timed = cells[k]
        draw(ax)
        if is_timed:
            timed.append(ax)
    _time_axes(timed, traces)
    return fig, top


def _time_cell(traces, groups: list[list[str]], k: int, velocities: bool):
    """The overview's panel of the k-th group of coordinates (or velocities); None past
    the last group. With no coordinates at all, one empty panel as before."""
    if not groups:
        return (lambda ax: panels.time_panel(ax, traces, [], velocities=velocities), True) \
            if k == 0 else None
    if k >= len(groups):
        return None
    chosen = groups[k]
    return (lambda ax: panels.time_panel(ax, traces, chosen, velocities=velocities), True)


def _phase_cell(ax, traces, name: str) -> None:
    # No constraints, no residual to watch: the first coordinate's phase portrait.
    panels.phase_panel(ax, traces, name, 0)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"phase portrait of {name} (no constraints)", fontsize=9)


def _path_cell(ax, traces, names: list[str]) -> None:
    panels.path_panel(ax, traces, names, equal=_equal(traces, names, "auto"))
    ax.grid(True, alpha=0.3)
    ax.set_title("path (no invariants in the spec)", fontsize=9)


def _residuals(traces, opts: Options, title_lines: int):
    energy = energy_panels.has_energy(traces)
    fig, top, axes = _figure(3 if energy else 2, 1, title_lines)
    panels.residual_panel(axes[0, 0], traces)
    panels.drift_panel(axes[1, 0], traces, _invariants(traces, opts))
    if energy:
        energy_panels.balance_panel(axes[2, 0], traces)
    _time_axes(list(axes.ravel()), traces)
    return fig, top


def _timeseries(traces, opts: Options, title_lines: int):
    names = _coordinates(traces, opts)
    vnames = _coordinates(traces, opts, "velocities")
    inv = _invariants(traces, opts)
    # Coordinates of other units or scales are stacked on panels of their own.
    rows = [("q", g) for g in coordinate_groups(traces, names)] + [
        ("q_dot", g) for g in coordinate_groups(traces, vnames, velocities=True)] + (
        [("I", inv)] if inv else [])
    if not rows:
        raise UsageError(f"plot {PLOT}: view timeseries: nothing to draw (every list is "
                         "'none')")
    fig, top, axes = _figure(len(rows), 1, title_lines, height=2.4)
    for ax, (kind, chosen) in zip(axes[:, 0], rows, strict=True):
        if kind == "I":
            panels.invariant_panel(ax, traces, chosen)
        else:
            panels.time_panel(ax, traces, chosen, velocities=kind == "q_dot")
    _time_axes(list(axes[:, 0]), traces)
    return fig, top


def _phase(traces, opts: Options, title_lines: int):
    names = _coordinates(traces, opts)
    cols = min(3, len(names))
    rows = -(-len(names) // cols)
    fig, top, axes = _figure(rows, cols, title_lines, height=3.4)
    for i, ax in enumerate(axes.ravel()):
        if i < len(names):
            panels.phase_panel(ax, traces, names[i], i)
            ax.grid(True, alpha=0.3)
        else:
            ax.set_axis_off()
    return fig, top


def _path(traces, opts: Options, title_lines: int):
    default = traces[0].run.names[:3]
    names = _coordinates(traces, opts) if opts.text("coordinates") else default
    if len(names) not in (2, 3):
        raise UsageError(f"plot {PLOT}: view path: needs 2 or 3 coordinates (option "
                         f"coordinates=x,y[,z]), got {len(names)}: {', '.join(names)}; a "
                         "one-coordinate system has view=phase or view=timeseries")
    aspect = opts.text("aspect")
    if aspect not in ("auto", "equal", "data"):
        raise UsageError(f"plot {PLOT}: option aspect: expected auto, equal or data, got "
                         f"'{aspect}'")
    equal = _equal(traces, names, aspect)
    fig, top, axes = _figure(1, 1, title_lines, projection="3d" if len(names) == 3 else None,
                        height=6.5)
    ax = axes[0, 0]
    panels.path_panel(ax, traces, names, equal)
    if len(names) == 2:
        ax.grid(True, alpha=0.3)
    if len(traces) > 1:
        panels.quantity_legend(ax, [(tr.label, panels.colour(k))
                                    for k, tr in enumerate(traces)])
    return fig, top


def _equal(traces, names: list[str], aspect: str) -> bool:
    """Equal axes: when asked, or (auto) when the coordinates' ranges are alike."""
    if aspect != "auto":
        return aspect == "equal"
    spans = [max(float(np.ptp(tr.run.coord(n))) for tr in traces) for n in names]
    return min(spans) > 0 and max(spans) / min(spans) < EQUAL_ASPECT_RATIO


def _title_lines(traces, custom: str) -> list[str]:
    """Line 1: what is shown (the spec's name, its file relative to the current folder
    and the ``--set`` overrides the runs share); then one line per file: its own
    overrides (when they differ), status, solver, measured numbers."""
    runs = [tr.run for tr in traces]
    specs = ", ".join(dict.fromkeys(r.spec_name for r in runs))
    sources = ", ".join(dict.fromkeys(shown_path(r.spec_source) for r in runs
                                      if r.spec_source))
    settings = {r.settings for r in runs}
    # The family's N = 40 run and its N = 8 run are told apart by their overrides: in the
    # headline when every file shares them, else on each file's line.
    shared = settings.pop() if len(settings) == 1 and not custom else ""
    where = "; ".join(part for part in (sources, shared) if part)
    head = custom or (f"{specs}: {len(runs)} runs overlaid" if len(runs) > 1 else specs)
    lines = [head + (f"   ({where})" if where and not custom else "")]
    for tr in traces:
        r = tr.run
        prefix = f"[{_dash_name(tr.style)}] {tr.label}: " if len(traces) > 1 else ""
        own = f"{r.settings}; " if r.settings and not shared else ""
        status = r.status if r.status == "ok" else f"{r.status.upper()} ({r.message})"
        s = r.solver
        lines.append(f"{prefix}{own}status {status}; {r.formulation} formulation, "
                     f"{s.get('method', '?')}, {s.get('backend', '?')} backend, rtol "
                     f"{float(s.get('rtol', 0)):.1e}, atol {float(s.get('atol', 0)):.1e}; "
                     f"t in [{float(r.t[0]):g}, {float(r.t[-1]):g}], {len(r.t)} samples")
        measured = _measured(r)
        if measured:
            lines.append(("    " if prefix else "") + measured)
        if r.events is not None:
            lines.append(("    " if prefix else "") + _events_line(r.events))
    if any("(k " in line for line in lines):
        lines.append("k: growth exponent of the running maximum (bold lines), max |v| ~ "
                     "(t - t0)^k: 0 bounded, 1 linear, 2 quadratic growth")
    return lines


def _events_line(events: dict) -> str:
    """The title's line of a run's events: counts by kind and how they are marked."""
    counts = {kind: events["kind"].count(kind) for kind in dict.fromkeys(events["kind"])}
    by_kind = ", ".join(f"{kind} {k}" for kind, k in counts.items())
    return (f"events {len(events['t'])}" + (f" ({by_kind}): vertical lines on the time "
                                            "axes, grey record, red stop"
                                            if counts else ""))


def _measured(run: Run) -> str:
    m, parts = run.metrics, []
    for key, symbol in (("holonomic", "|φ|"), ("holonomic_rate", "|dφ/dt|"),
                        ("nonholonomic", "|ψ|")):
        if f"max_abs_{key}" in m:
            parts.append(f"max {symbol} {float(m[f'max_abs_{key}']):.2e}"
                         + _k(m, key))
    for name in run.invariants:
        if f"max_rel_drift_{name}" in m:
            parts.append(f"max drift {name} {float(m[f'max_rel_drift_{name}']):.2e}"
                         + _k(m, f"drift_{name}"))
    balance = energy_panels.balance_text(m)
    return "; ".join(parts + ([balance] if balance else []))


def _k(metrics: dict, key: str) -> str:
    k = metrics.get(f"growth_exponent_{key}")
    return f" (k {panels.exponent(k)})" if k is not None else ""


def _dash_name(style) -> str:
    return {"-": "solid", "--": "dashed", ":": "dotted", "-.": "dash-dot"}.get(
        style, "dash-dot-dot" if style == panels.FILE_STYLES[4] else "sparse dots")


def _title_block(top, lines: list[str]) -> None:
    """The title block: the headline in bold, then the files' lines (a run that did not
    finish in red)."""
    height = top.get_figure(root=True).get_size_inches()[1] * top.bbox.height / \
        top.get_figure(root=True).bbox.height
    line = TITLE_LINE / height  # one line, as a fraction of the block
    top.text(0.01, 1 - 0.3 * line, lines[0], fontsize=12, fontweight="bold", va="top",
             ha="left")
    for i, text in enumerate(lines[1:], start=1):
        bad = "status " in text and "status ok" not in text
        top.text(0.01, 1 - (i + 0.6) * line, text, fontsize=9, va="top", ha="left",
                 color="tab:red" if bad else "0.15")


def _metric_keys(runs: list[Run]) -> list[str]:
    return sorted({k for r in runs for k in r.metrics if k.startswith(("max_", "growth_"))})
