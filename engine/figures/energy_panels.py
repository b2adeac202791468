"""The energy panels of the run plots: the energy E with E(t_start) + W, and the balance.

A run whose spec has a `potential` or a `kinetic_energy` keeps E, the work W of every
force but -dV/dq and the balance B = E - E(t_start) - W (the datasets `energy`, `work`,
`energy_balance`; see docs/results-format.md). Along the true motion B is zero, so |B| is
the integration error of a damped or driven system, which has no conserved energy whose
drift the drift panel could show. The overview and the residuals view draw these panels
whenever the file has them.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.figures.run_panels import (
    COVER_STYLE,
    Trace,
    empty_note,
    exact_note,
    file_legend,
    log_series,
    quantity_legend,
    quantity_marks,
    thin,
)

#: Colours of E and of E(t_start) + W (the two curves that agree along the true motion).
ENERGY_COLOUR, WORK_COLOUR = "tab:blue", "tab:orange"
#: Colour of |B|.
BALANCE_COLOUR = "tab:red"


def has_energy(traces: list[Trace]) -> bool:
    """Whether any of the files keeps the energy balance."""
    return any(tr.run.energy is not None and tr.run.work is not None for tr in traces)


def energy_panel(ax, traces: list[Trace]) -> None:
    """E(t) and E(t_start) + W(t): the energy and what the work done accounts for. The two
    lie on each other when the balance holds, so the second is drawn dashed (in an
    overlay, whose dashes name the files: with open markers) over the first."""
    single = len(traces) == 1
    for tr in traces:
        run = tr.run
        if run.energy is None or run.work is None:
            continue
        energy = np.asarray(run.energy, dtype=float)
        ax.plot(*thin(run.t, energy), color=ENERGY_COLOUR, ls=tr.style, lw=1.4)
        ax.plot(*thin(run.t, energy[0] + np.asarray(run.work, dtype=float)),
                color=WORK_COLOUR, ls=COVER_STYLE if single else tr.style, lw=1.2,
                **quantity_marks(1, 2))
    ax.set_ylabel("energy $E$")
    quantity_legend(ax, [("E", ENERGY_COLOUR),
                         ("E(t0) + W (work of the other forces)", WORK_COLOUR,
                          COVER_STYLE if single else "-", quantity_marks(1, 2))])
    file_legend(ax, traces, title="files")


def balance_panel(ax, traces: list[Trace]) -> None:
    """|B(t)| = |E - E(t_start) - W| on a log axis (thin: the values, bold: their running
    maximum), the legend giving the run's max |B| relative to the energy it exchanged
    (its `max_rel_energy_balance` metric)."""
    entries, drawn, exact = [], False, []
    for tr in traces:
        run = tr.run
        if run.energy_balance is None:
            continue
        if not log_series(ax, run.t, np.abs(np.asarray(run.energy_balance, dtype=float)),
                          BALANCE_COLOUR, tr.style, raw=len(traces) == 1):
            exact.append("B")
            continue
        drawn = True
        if len(traces) == 1:
            rel = run.metrics.get("max_rel_energy_balance")
            entries.append(("|B|" + (f"  (max {float(rel):.1e} of the energy exchanged)"
                                     if rel is not None else ""), BALANCE_COLOUR))
    ax.set_ylabel("energy balance $|E - E(t_0) - W|$")
    if not drawn:
        empty_note(ax, "balance exactly zero" if exact else "no energy balance in the file")
        return
    quantity_legend(ax, entries or [("|B|", BALANCE_COLOUR)])
    file_legend(ax, traces)
    exact_note(ax, exact, "exactly zero")


def balance_text(metrics: dict) -> str:
    """``max |B| 1.22e-09 (rel 7.8e-11)`` for the title block; empty without a balance."""
    if "max_abs_energy_balance" not in metrics:
        return ""
    text = f"max |B| {float(metrics['max_abs_energy_balance']):.2e}"
    if "max_rel_energy_balance" in metrics:
        text += f" (rel {float(metrics['max_rel_energy_balance']):.1e})"
    return text
