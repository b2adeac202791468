"""What the sweep plots share: a summary column by name, the verdicts' order and colours.

Used by :mod:`.stability_map` (two swept parameters) and :mod:`.sweep_curves` (one).
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.analysis.verdicts import ASYMPTOTIC, INCONCLUSIVE, STABLE, UNSTABLE
from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import VERDICT_COLOURS

#: Verdicts from most to least stable: the stripes of a point, left to right, and the
#: count curves, first to last.
VERDICT_ORDER = (ASYMPTOTIC, STABLE, INCONCLUSIVE, UNSTABLE)
#: The class of a point where no equilibrium was found.
NONE_FOUND = "no equilibria"
#: The sweep plots' verdict colours: those of every figure, with asymptotic stability
#: darker than (Lyapunov) stability so that the two can be told apart side by side.
MAP_COLOURS = {**VERDICT_COLOURS, ASYMPTOTIC: "darkgreen", NONE_FOUND: "lightgrey"}


def column(summary: dict, name: str, plot: str) -> np.ndarray:
    """The summary column ``name`` (inputs, metrics, cost or verdict counts), shape (N,).

    Raises
    ------
    UsageError
        When the summary has no such column (the message lists those it has).
    """
    for group in ("inputs", "metrics", "cost", "verdicts"):
        if name in summary[group]:
            return np.asarray(summary[group][name], dtype=float)
    known = sorted({k for g in ("inputs", "metrics", "cost") for k in summary[g]})
    raise UsageError(f"plot {plot}: the summary has no column '{name}' (columns: "
                     f"{', '.join(known)})")
