"""Which coordinates share an axis in the run plots: those of one unit, or of one scale.

A turntable's angle that winds up to 150 rad drawn on the axis of lengths of about 1 m
flattens the lengths into a line. The coordinate and velocity panels are therefore split
into groups, each drawn on its own axes:

- by unit, where the result file names the coordinates' units (the spec's `units`
  section, recorded as `coordinate_units`): one group per unit text;
- by scale otherwise (and for the coordinates the `units` section leaves out): sorted by
  their largest magnitude, a new group starts where that magnitude drops by more than
  :data:`SCALE_GAP` (an order of magnitude) from the previous coordinate's, so a family
  whose members spread evenly from 1 to 40 (a chain's x1 .. x40) stays on one axis.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.figures.run_panels import Trace, common_units

#: Coordinates whose largest magnitudes differ by more than this factor, with no
#: coordinate in between, are drawn on separate axes.
SCALE_GAP = 10.0
#: Most axes one panel is split into (more groups are merged, closest scales first).
MAX_GROUPS = 4
#: A magnitude below this fraction of the largest is zero at the plot's scale: such a
#: coordinate (rounding noise of a planar motion's z) joins the smallest group instead of
#: getting an axis of its own.
ZERO_FRACTION = 1e-12


def coordinate_groups(traces: list[Trace], names: list[str],
                      velocities: bool = False) -> list[list[str]]:
    """``names`` split into the groups that share an axis, each in ``names``' order and
    the groups in the order of their first member.

    Parameters
    ----------
    traces : list of Trace
        The overlaid files (a unit counts where every file names it alike; a scale is the
        largest over the files).
    names : list of str
        Coordinate names.
    velocities : bool
        Whether the velocities are drawn (their scales decide, the units follow the
        coordinates').
    """
    if not names:
        return []
    units = common_units(traces)
    by_unit: dict[str, list[str]] = {}
    bare = []
    for name in names:
        if units.get(name):
            by_unit.setdefault(units[name], []).append(name)
        else:
            bare.append(name)
    groups = list(by_unit.values()) + _by_scale(traces, bare, velocities)
    while len(groups) > MAX_GROUPS:  # the two smallest unit groups, or closest scales
        groups.sort(key=len)
        groups = [groups[0] + groups[1], *groups[2:]]
    order = {n: k for k, n in enumerate(names)}
    groups = [sorted(g, key=order.__getitem__) for g in groups]
    return sorted(groups, key=lambda g: order[g[0]])


def _magnitude(traces: list[Trace], name: str, velocities: bool) -> float:
    peaks = [np.nanmax(np.abs(tr.run.vel(name) if velocities else tr.run.coord(name)),
                       initial=0.0) for tr in traces]
    peak = float(max(peaks))
    return peak if np.isfinite(peak) else 0.0


def _by_scale(traces: list[Trace], names: list[str], velocities: bool) -> list[list[str]]:
    """Groups of ``names`` whose largest magnitudes are within :data:`SCALE_GAP` of the
    next one's, at most :data:`MAX_GROUPS` (the smallest gaps closed first)."""
    if not names:
        return []
    peaks = {n: _magnitude(traces, n, velocities) for n in names}
    top = max(peaks.values())
    zero = [n for n in names if not peaks[n] > top * ZERO_FRACTION]
    ranked = sorted((n for n in names if n not in zero), key=peaks.__getitem__,
                    reverse=True)
    if not ranked:
        return [list(names)]
    groups, gaps = [[ranked[0]]], []
    for prev, name in zip(ranked, ranked[1:], strict=False):
        ratio = peaks[prev] / peaks[name]
        if ratio > SCALE_GAP:
            groups.append([])
            gaps.append(ratio)
        groups[-1].append(name)
    while len(groups) > MAX_GROUPS:
        k = int(np.argmin(gaps))
        groups[k:k + 2] = [groups[k] + groups[k + 1]]
        gaps.pop(k)
    groups[-1] += zero
    return groups
