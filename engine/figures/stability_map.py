"""A map over two swept parameters, drawn from a sweep's ``summary.h5`` (`cdyn sweep`).

For equilibria sweeps (``--task equilibria``) each point is coloured by the most stable
verdict among the equilibrium sets found at those parameter values (the colours of
:mod:`._common`: green stable, orange inconclusive, red unstable, grey none found); for
run sweeps by the run's status, or by a summary column (``--option metric=NAME``, e.g.
``max_abs_holonomic``) on a colour scale. Failed tasks are black crosses in every mode.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cdyn.engine.analysis.verdicts import ASYMPTOTIC, INCONCLUSIVE, STABLE, UNSTABLE
from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import VERDICT_COLOURS, Options, make_meta, new_figure, save_png

#: Verdicts from most to least stable: a point shows the first one present.
_ORDER = (ASYMPTOTIC, STABLE, INCONCLUSIVE, UNSTABLE)
_NONE = "no equilibria"
_STATUS_COLOURS = {"ok": "tab:green", "failed": "black"}


def _column(summary: dict, name: str, plot: str) -> np.ndarray:
    for group in ("inputs", "metrics", "cost", "verdicts"):
        if name in summary[group]:
            return np.asarray(summary[group][name], dtype=float)
    known = sorted({k for g in ("inputs", "metrics", "cost") for k in summary[g]})
    raise UsageError(f"plot {plot}: the summary has no column '{name}' (columns: "
                     f"{', '.join(known)})")


def _best_verdict(summary: dict, i: int) -> str:
    for verdict in _ORDER:
        counts = summary["verdicts"].get(verdict)
        if counts is not None and counts[i] > 0:
            return verdict
    return _NONE


def stability_map(inputs: list[Path], output: Path, options: dict[str, str]) -> str:
    """Stability map over two swept parameters (input: a sweep folder or its summary.h5)."""
    from cdyn.engine.batch.summary import read_summary

    plot = "stability-map"
    opts = Options(plot, options, {"x": "", "y": "", "metric": "", "log": ""})
    if len(inputs) != 1:
        raise UsageError(f"plot {plot}: expected one sweep folder (or summary.h5), got "
                         f"{len(inputs)} inputs")
    summary = read_summary(inputs[0])
    swept = [k for k in _json_list(summary["attrs"].get("swept", "[]"))
             if k in summary["inputs"]] or list(summary["inputs"])
    x_name = opts.text("x") or (swept[0] if swept else "")
    y_name = opts.text("y") or (swept[1] if len(swept) > 1 else "")
    if not x_name or not y_name:
        raise UsageError(f"plot {plot}: the sweep varies {len(swept)} input(s) "
                         f"({', '.join(swept) or 'none'}); a map needs two (--option x=NAME "
                         "--option y=NAME)")
    x, y = _column(summary, x_name, plot), _column(summary, y_name, plot)
    status = summary["status"]
    failed = status == "failed"
    kind = str(summary["attrs"].get("task", "run"))
    metric = opts.text("metric")
    log_axes = {a.strip() for a in opts.text("log").split(",") if a.strip()}
    if log_axes - {"x", "y", "metric"}:
        raise UsageError(f"plot {plot}: option log: expected a comma list of x, y, metric")
    fig = new_figure((7.5, 6.0))
    ax = fig.add_subplot()
    ok = ~failed
    size = max(12.0, min(220.0, 9000.0 / max(len(x), 1)))
    measured: dict = {"n_points": int(len(x)), "n_failed": int(failed.sum())}
    if metric:
        values = _column(summary, metric, plot)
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
    else:
        if kind == "equilibria":
            classes = np.array([_best_verdict(summary, i) if ok[i] else "failed"
                                for i in range(len(x))], dtype=object)
            colours = {**VERDICT_COLOURS, _NONE: "lightgrey"}
            order = (*_ORDER, _NONE)
            what = "coloured by the most stable verdict of `cdyn equilibria` at each point"
        else:
            classes = status
            colours = _STATUS_COLOURS
            order = ("ok",)
            what = "coloured by run status"
        for label in order:
            sel = (classes == label) & ok
            if sel.any():
                ax.scatter(x[sel], y[sel], s=size, marker="s", color=colours[label],
                           label=f"{label} ({int(sel.sum())})")
                measured[label] = int(sel.sum())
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
        ax.legend(loc="best", fontsize=8)
    spec = str(summary["attrs"].get("spec_name", ""))
    title = f"{spec}: {kind} sweep over ({x_name}, {y_name})"
    ax.set_title(title, fontsize=11)
    caption = (f"stability map of {spec} over ({x_name}, {y_name}), {len(x)} points, "
               f"{int(failed.sum())} failed, {what}")
    save_png(fig, output, plot, make_meta(
        plot, title, caption, f"one square per sweep task at its ({x_name}, {y_name}), {what}",
        "", measured, [str(summary["path"])]))
    return caption


def _json_list(text) -> list:
    import json

    try:
        value = json.loads(text)
    except (TypeError, ValueError):
        return []
    return value if isinstance(value, list) else []
