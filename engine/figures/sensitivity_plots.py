"""The views of a run result that read its sensitivities or its fit.

- ``sensitivity``: one panel per parameter (or initial value) of a ``--sensitivities``
  run, d q_i/d p against t (solid) and d q_dot_i/d p (dashed), every coordinate or the
  chosen ones (option ``coordinates``);
- ``fit`` (the default of a `cdyn fit -o FIT.h5` file): one panel per fitted data
  column, the data as points and the fitted model as a line, and below it the residuals
  data - model.

Both take the figure helpers of :mod:`.run_plots` (passed in: this module imports nothing
of it).
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures.run_panels import colour


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def sensitivity_view(traces, names: list[str], figure, time_axes, title_lines: int,
                     plot: str):
    """The ``sensitivity`` view (see the module): (figure, title subfigure)."""
    for tr in traces:
        if tr.run.sensitivities is None:
            raise UsageError(f"plot {plot}: view sensitivity: {tr.run.path} holds no "
                             "sensitivities (run it with --sensitivities NAME,...)")
    targets = traces[0].run.sensitivity_names
    fig, top, axes = figure(len(targets), 1, title_lines, height=2.4)
    n = len(traces[0].run.names)
    for ax, target in zip(axes[:, 0], targets, strict=True):
        for tr in traces:
            run = tr.run
            if target not in run.sensitivity_names:
                continue
            S = run.sensitivities[:, run.sensitivity_names.index(target), :]
            for i, name in enumerate(names):
                j = run.names.index(name)
                ax.plot(run.t, S[:, j], color=colour(i), ls=tr.style, lw=1.2,
                        label=f"d{name}/d{target}" if tr is traces[0] else None)
                ax.plot(run.t, S[:, n + j], color=colour(i), ls=tr.style, lw=0.8,
                        alpha=0.6, dashes=(4, 2),
                        label=f"d{name}_dot/d{target}" if tr is traces[0] else None)
        ax.set_ylabel(f"d(q, q_dot)/d{target}")
        ax.legend(fontsize=8, loc="best")
    time_axes(list(axes[:, 0]), traces)
    return fig, top


def fit_view(traces, figure, time_axes, title_lines: int, plot: str):
    """The ``fit`` view (see the module): (figure, title subfigure)."""
    run = traces[0].run
    if run.fit is None:
        raise UsageError(f"plot {plot}: view fit: {run.path} is no `cdyn fit -o` file")
    fit = run.fit
    columns = [_text(c) for c in fit["columns"]]
    fig, top, axes = figure(2 * len(columns), 1, title_lines, height=1.8)
    t = fit["t"]
    for k, column in enumerate(columns):
        ax, res = axes[2 * k, 0], axes[2 * k + 1, 0]
        data, model = fit["data"][:, k], fit["fitted"][:, k]
        ok = np.isfinite(data)
        ax.plot(t[ok], data[ok], ".", color="0.4", ms=3, label=f"{column} (data)")
        ax.plot(t, model, color=colour(k), lw=1.2, label=f"{column} (fit)")
        ax.set_ylabel(column)
        ax.legend(fontsize=8, loc="best")
        res.plot(t[ok], (data - model)[ok], ".", color=colour(k), ms=3)
        res.axhline(0.0, color="0.5", lw=0.6)
        res.set_ylabel(f"{column}: data - fit")
    time_axes(list(axes[:, 0]), traces)
    return fig, top
