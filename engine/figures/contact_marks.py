"""Contact in `cdyn animate`'s planar frames: the unilateral rows, their events.

For a result of a spec with `constraints.unilateral` rows (the datasets ``unilateral``,
``unilateral_active`` and the ``events`` group), each frame shows

- every row whose gap is a line in a drawn point's coordinates (g = a x + b y + c of the
  coordinates a point is drawn at, parameters at the run's values: a floor ``y``, a wall
  ``x - 5``) as that line, dashed grey while the row is free and solid orange while it
  is active (held at g = 0), labelled with the row's name;
- the drawn points of each active row ringed in orange (any row, a line or not: a
  string ``L**2 - x**2 - y**2``'s mass);
- each impact, contact and release event as a marker at the row's point, at the state
  the event stored, with its kind, row and time, on the frames from the event's time for
  :data:`MARK_FRAMES` frames.

The activity at a frame is that of the last sample at or before its time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cdyn.engine.figures import mechanism
from cdyn.engine.io.hdf5 import open_result
from cdyn.engine.spec.draw_section import DrawOptions

#: The event kinds drawn, and their markers' colours.
EVENT_COLOURS = {"impact": "#ff00ff", "contact": "#00b0b0", "release": "#ff8c00"}
#: How many frames an event's marker stays on, from the first frame at or after it.
MARK_FRAMES = 5
#: The colour of an active row (its line, the ring around its points).
ACTIVE_COLOUR = "#ff7f0e"
#: Longest legend label of a row's line (a legend wider than the frame would leave no
#: room for the axes).
LABEL_LENGTH = 24
#: Longest "active: ..." text.
STATUS_LENGTH = 60
#: A gap coefficient below this (relative to the largest) is no term of the line.
COEFFICIENT_TOL = 1e-12


@dataclass
class ContactData:
    """What a result says of its unilateral rows, mapped onto a drawing.

    Attributes
    ----------
    rows : list of str, shape (k,)
    active : ndarray, shape (N, k)
        1 where a row is active at a sample.
    events : list of (float, str, str, ndarray)
        (t, row, kind, q of shape (n,)) of the impact, contact and release events.
    lines : dict of int to (float, float, float)
        Row -> (a, b, c): the row's gap is a X + b Y + c in the drawing's coordinates.
    points : dict of int to list of int
        Row -> the drawn points its gap depends on.
    """

    rows: list[str]
    active: np.ndarray
    events: list = field(default_factory=list)
    lines: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)


def read_contact(run, draw: DrawOptions, spec_text: str, source: str, mapper=None
                 ) -> ContactData | None:
    """The contact data of ``run`` for ``draw`` (None without unilateral rows).

    ``mapper(data, r, gap, q)`` maps row ``r`` onto the drawing (its points and line:
    default the planar drawing's :func:`_map_row`; the 3-D one's is
    :func:`cdyn.engine.figures.body_contact.map_body_row`)."""
    # any format: a `cdyn modes` file played with --mode has no unilateral rows
    with open_result(run.path, None, mechanism.COMMAND) as f:
        if "unilateral" not in f or "unilateral_active" not in f:
            return None
        rows = [_text(v) for v in f["unilateral"][()]]
        active = np.asarray(f["unilateral_active"][()], dtype=float).reshape(len(run.t), -1)
        events = []
        if "events" in f and "q" in f["events"]:
            g = f["events"]
            for t, name, kind, q in zip(g["t"][()], g["name"][()], g["kind"][()],
                                        g["q"][()], strict=True):
                if _text(kind) in EVENT_COLOURS:
                    events.append((float(t), _text(name), _text(kind), np.asarray(q)))
    data = ContactData(rows, active, events)
    gaps = _gaps(spec_text, source, run.overrides)
    for r, name in enumerate(rows):
        if name in gaps:
            if mapper is None:
                _map_row(data, r, *gaps[name], draw)
            else:
                mapper(data, r, *gaps[name])
    return data


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _gaps(spec_text: str, source: str, overrides: dict) -> dict:
    """Row name -> (gap at the parameters' values, the coordinates' symbols)."""
    from cdyn.engine.spec.document import load_spec_text

    if not spec_text:
        return {}
    spec = load_spec_text(spec_text, source, {k: str(v) for k, v in overrides.items()})
    values = spec.parameter_substitution()
    return {row.name: (row.gap.subs(values), spec.q) for row in spec.unilateral}


def linear_terms(gap, q) -> tuple[set[str], dict[str, float] | None, float]:
    """(the coordinates a gap uses, their coefficients and the constant term when the
    gap is linear in them and independent of t, else None and 0)."""
    import sympy as sp

    used = [s for s in q if gap.has(s)]
    names = {s.name for s in used}
    if not used or gap.has(sp.Symbol("t", real=True)):
        return names, None, 0.0
    try:
        if sp.Poly(gap, *used).total_degree() > 1:
            return names, None, 0.0
        return (names, {s.name: float(sp.diff(gap, s)) for s in used},
                float(gap.subs({s: 0 for s in used})))
    except (sp.PolynomialError, TypeError, ValueError):
        return names, None, 0.0


def _map_row(data: ContactData, r: int, gap, q, draw: DrawOptions) -> None:
    """The row's points, and its line when its gap is linear in one point's x and y."""
    names, coeff, c = linear_terms(gap, q)
    data.points[r] = [i for i, p in enumerate(draw.points)
                      if any(isinstance(e, str) and e in names for e in p)]
    if coeff is None:
        return
    for i, (ex, ey) in enumerate(draw.points):
        if ex != ey and names <= {ex, ey}:
            a, b = coeff.get(ex, 0.0) if isinstance(ex, str) else 0.0, \
                coeff.get(ey, 0.0) if isinstance(ey, str) else 0.0
            if max(abs(a), abs(b)) > COEFFICIENT_TOL * max(1.0, abs(c)):
                data.lines[r] = (a, b, c)
                data.points[r] = [i]
                return


class ContactOverlay:
    """The contact artists of one planar animation (animated: drawn in each frame).

    Parameters
    ----------
    ax : matplotlib Axes
    data : ContactData
    draw : DrawOptions
    run : the run (its t, names, parameters)
    times : ndarray, shape (F,)
        The frames' times.
    """

    def __init__(self, ax, data: ContactData, draw: DrawOptions, run, times):
        self.ax, self.data, self.t, self.times = ax, data, np.asarray(run.t), times
        #: row -> the row whose line it shares
        self.same: dict[int, int] = {}
        self.lines = {}
        seen: dict[tuple, int] = {}
        for r, (a, b, c) in data.lines.items():
            # rows on one line (a chain's masses on one floor) draw it once, labelled by
            # the first row
            key = tuple(np.round(np.array([a, b, c]) / np.hypot(a, b), 9))
            if key in seen:
                self.same[r] = seen[key]
                continue
            seen[key] = r
            more = sum(1 for v in data.lines.values() if tuple(np.round(
                np.array(v) / np.hypot(v[0], v[1]), 9)) == key) - 1
            label = f"{more + 1} rows" if more else data.rows[r]
            label = label if len(label) <= LABEL_LENGTH else label[:LABEL_LENGTH - 3] + "..."
            # Two points of a X + b Y + c = 0: the one nearest the origin, and a step
            # along the line (axline draws it across the whole axes).
            n2 = a * a + b * b
            p0 = (-a * c / n2, -b * c / n2)
            self.lines[r] = ax.axline(p0, (p0[0] + b, p0[1] - a), ls="--", lw=1.5,
                                      color="0.45", zorder=1, animated=True,
                                      label=f"{label}: gap = 0")
            self.lines[r].set_in_layout(False)
        self.rings = ax.scatter([], [], s=260, facecolors="none",
                                edgecolors=ACTIVE_COLOUR, linewidths=2.5, zorder=6,
                                animated=True)
        self.status = ax.text(0.02, 0.91, "", transform=ax.transAxes, va="top",
                              fontsize=9, color=ACTIVE_COLOUR, animated=True)
        self.status.set_in_layout(False)
        self.marks = []
        for t_e, name, kind, q in data.events:
            r = data.rows.index(name) if name in data.rows else None
            xy = mechanism.positions(draw, run.names, q[None, :], run.parameters)[0]
            where = xy[data.points[r]] if r is not None and data.points.get(r) else \
                np.zeros((0, 2))
            marker = ax.scatter(where[:, 0], where[:, 1], s=180, marker="*",
                                color=EVENT_COLOURS[kind], edgecolors="k",
                                linewidths=0.6, zorder=7, animated=True)
            label = ax.annotate(f"{kind} {name}, t = {t_e:.4g}",
                                tuple(where[0]) if len(where) else (0.5, 0.5),
                                xycoords="data" if len(where) else "axes fraction",
                                xytext=(10, -18), textcoords="offset points", fontsize=8,
                                color=EVENT_COLOURS[kind], animated=True)
            label.set_in_layout(False)  # drawn per frame; its text may reach outside
            self.marks.append((t_e, marker, label))
        step = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
        #: how long (simulated time) a marker stays on
        self.span = MARK_FRAMES * step

    def shown_events(self, k: int) -> list[int]:
        """The indices of the events marked on frame ``k``: those at or before its time
        and after the time MARK_FRAMES frames earlier (each on MARK_FRAMES frames)."""
        tk = self.times[k]
        slack = 1e-9 * max(1.0, abs(tk))
        return [i for i, (t_e, _, _) in enumerate(self.marks)
                if tk - self.span < t_e - slack <= tk]

    def draw(self, k: int, here: np.ndarray) -> None:
        """Draw frame ``k``'s contact artists; ``here`` the points' positions (P, 2)."""
        j = max(int(np.searchsorted(self.t, self.times[k], side="right")) - 1, 0)
        active = [r for r in range(len(self.data.rows)) if self.data.active[j, r] > 0.5]
        lit = {self.same.get(r, r) for r in active}
        for r, line in self.lines.items():
            on = r in lit
            line.set_linestyle("-" if on else "--")
            line.set_color(ACTIVE_COLOUR if on else "0.45")
            line.set_linewidth(3.0 if on else 1.5)
            self.ax.draw_artist(line)
        ringed = sorted({i for r in active for i in self.data.points.get(r, [])})
        self.rings.set_offsets(here[ringed] if ringed else np.zeros((0, 2)))
        self.ax.draw_artist(self.rings)
        text = "active: " + ", ".join(self.data.rows[r] for r in active) if active else ""
        self.status.set_text(text if len(text) <= STATUS_LENGTH else
                             text[:STATUS_LENGTH - 3] + "...")
        self.ax.draw_artist(self.status)
        shown = self.shown_events(k)
        for i in shown:
            self.ax.draw_artist(self.marks[i][1])
        if shown:  # one label: simultaneous events (a chain landing) would overlap
            label = self.marks[shown[-1]][2]
            text = label.get_text().split(" (+")[0]
            label.set_text(text + (f" (+{len(shown) - 1})" if len(shown) > 1 else ""))
            self.ax.draw_artist(label)

    def swatches(self) -> list[str]:
        """The colours the frames may show beyond the last one's (a GIF's palette is the
        last frame's: these are added to it)."""
        return [*EVENT_COLOURS.values(), ACTIVE_COLOUR]
