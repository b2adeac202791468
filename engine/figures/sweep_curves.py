"""A sweep over one parameter as curves against it (what `cdyn plot stability-map` draws
when the sweep varies one input).

With ``--option metric=NAME`` a summary column (e.g. ``max_abs_holonomic``,
``max_rel_drift_energy``) against the swept parameter, one marker per task joined in the
parameter's order (``--option log=x,metric`` for log axes). Without it, for an equilibria
sweep, the number of equilibrium sets of each verdict against the parameter (one curve
per verdict, the colours of every figure): where a curve steps, sets appear, vanish or
change stability. Failed tasks are black crosses on the parameter axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import Options, make_meta, new_figure, save_png
from cdyn.engine.figures.sweep_columns import MAP_COLOURS, VERDICT_ORDER, column

PLOT = "stability-map"
#: Line widths and markers of the count curves, most stable verdict first: where two
#: verdicts have equal counts the later, thinner curve lies inside the earlier one and
#: both stay visible (an offset would misstate the counts).
COUNT_WIDTHS = (5.0, 3.6, 2.2, 1.2)
COUNT_MARKERS = ("o", "s", "^", "D")


def sweep_curves(summary: dict, x_name: str, opts: Options, output: Path) -> str:
    """Draw the curves of a one-parameter sweep; return the caption."""
    x = column(summary, x_name, PLOT)
    failed = summary["status"] == "failed"
    ok = ~failed
    order = np.argsort(x, kind="stable")
    metric = opts.text("metric")
    kind = str(summary["attrs"].get("task", "run"))
    log_axes = {a.strip() for a in opts.text("log").split(",") if a.strip()}
    if log_axes - {"x", "metric"}:
        raise UsageError(f"plot {PLOT}: option log: a one-parameter sweep has the axes x "
                         "and metric")
    fig = new_figure((8.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    measured: dict = {"n_points": int(len(x)), "n_failed": int(failed.sum()), "x": x_name}
    if metric:
        values = column(summary, metric, PLOT)
        sel = order[ok[order] & np.isfinite(values[order])]
        if "metric" in log_axes:
            sel = sel[values[sel] > 0]
            ax.set_yscale("log")
        if not len(sel):
            raise UsageError(f"plot {PLOT}: no finished task has a value of {metric}"
                             + (" > 0 (log axis)" if "metric" in log_axes else ""))
        ax.plot(x[sel], values[sel], "o-", color="tab:blue", ms=4, label=metric)
        ax.set_ylabel(metric)
        measured[metric] = {"x": x[sel].tolist(), "values": values[sel].tolist()}
        what = f"{metric} against {x_name}"
    elif kind == "equilibria":
        sel = order[ok[order]]
        measured["counts"] = {}
        for k, verdict in enumerate(VERDICT_ORDER):
            counts = summary["verdicts"].get(verdict)
            if counts is None or not np.nansum(counts[sel]) > 0:
                continue
            n = np.nan_to_num(counts[sel])
            ax.step(x[sel], n, where="mid", color=MAP_COLOURS[verdict], lw=COUNT_WIDTHS[k],
                    alpha=0.85, zorder=2 + k, marker=COUNT_MARKERS[k],
                    ms=COUNT_WIDTHS[k] + 3, label=verdict)
            measured["counts"][verdict] = n.astype(int).tolist()
        measured["x_values"] = x[sel].tolist()
        ax.set_ylabel("equilibrium sets")
        ax.yaxis.get_major_locator().set_params(integer=True)
        ax.set_ylim(bottom=-0.3)
        what = f"the number of equilibrium sets of each verdict against {x_name}"
    else:
        raise UsageError(f"plot {PLOT}: a one-parameter run sweep is drawn as a summary "
                         "column against the parameter: --option metric=NAME (e.g. "
                         "max_abs_holonomic)")
    if failed.any():
        ax.plot(x[failed], np.full(int(failed.sum()), ax.get_ylim()[0]), "x", color="black",
                ms=8, clip_on=False, label=f"failed ({int(failed.sum())})")
    if "x" in log_axes:
        ax.set_xscale("log")
    ax.set_xlabel(x_name)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8)
    spec = str(summary["attrs"].get("spec_name", ""))
    title = f"{spec}: {kind} sweep over {x_name}"
    ax.set_title(title, fontsize=11)
    caption = f"{what}, {len(x)} tasks of {spec}, {int(failed.sum())} failed"
    save_png(fig, output, PLOT, make_meta(PLOT, title, caption, what, "", measured,
                                          [str(summary["path"])]))
    return caption
