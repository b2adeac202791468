"""Contact in `cdyn animate`'s 3-D frames (rigid bodies with unilateral rows).

A row whose gap is linear in one free body's position coordinates (``ball_z - r``: the
plane z = r its frame's origin stays above) is drawn as that plane across the view,
grey while the row is free and orange while it is active; the bodies of active rows
are ringed in orange at their origin; each impact, contact and release event is a
marker at the body's origin at the event's state, with its kind, row and time, on
:data:`~.contact_marks.MARK_FRAMES` frames from the event (as in the planar frames,
:mod:`.contact_marks`).
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.figures.contact_marks import (
    ACTIVE_COLOUR,
    EVENT_COLOURS,
    MARK_FRAMES,
    ContactData,
    linear_terms,
)
from cdyn.engine.spec.body_scene import BodyScene


def body_mapper(scene: BodyScene):
    """The ``mapper`` of :func:`~.contact_marks.read_contact` for a 3-D drawing: a row's
    bodies (those whose coordinates it uses) and its plane ``(a1, a2, a3, d)``, the gap
    a . X + d of the body origin X, when it is linear in one free body's x, y, z."""

    def mapper(data: ContactData, r: int, gap, q) -> None:
        names, coeff, d = linear_terms(gap, q)
        data.points[r] = [b for b, body in enumerate(scene.bodies)
                          if any(n.startswith(f"{body.name}_") for n in names)]
        if coeff is None:
            return
        for b, body in enumerate(scene.bodies):
            axes = [f"{body.name}_{a}" for a in ("x", "y", "z")]
            if names <= set(axes) and {s.name for s in body.origin.free_symbols} == \
                    set(axes):
                a = np.array([coeff.get(n, 0.0) for n in axes])
                if np.any(a != 0):
                    data.lines[r] = (*a, d)
                    data.points[r] = [b]
                return

    return mapper


class BodyContact:
    """The contact artists of one 3-D animation, drawn in each frame over the bodies.

    Parameters
    ----------
    frames : BodyFrames
        The drawing (its axes, limits, bodies' origins and frame times).
    data : ContactData
    run : the run (t, names)
    """

    def __init__(self, frames, data: ContactData, run):
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.frames, self.data, self.t = frames, data, np.asarray(run.t)
        ax = frames.ax
        self.planes = {}
        limits = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
        for r, (a1, a2, a3, d) in data.lines.items():
            corners = _plane_corners(np.array([a1, a2, a3]), d, limits)
            if corners is None:
                continue
            poly = Poly3DCollection([corners], animated=True, linewidths=0.8)
            ax.add_collection3d(poly)
            label = ax.text(*corners[0], f"{data.rows[r]}: gap = 0", fontsize=8,
                            color="0.3", animated=True)
            self.planes[r] = (poly, label)
        self.rings = ax.plot([], [], [], "o", ms=16, mfc="none", mec=ACTIVE_COLOUR,
                             mew=2.5, animated=True)[0]
        self.marks = []
        scene = frames.scene
        for t_e, name, kind, q in data.events:
            r = data.rows.index(name) if name in data.rows else None
            bodies = data.points.get(r, []) if r is not None else []
            where = scene.origins(np.array([t_e]), q[None, :], list(run.names))[0, bodies]
            marker = ax.plot(where[:, 0], where[:, 1], where[:, 2], "*", ms=14,
                             color=EVENT_COLOURS[kind], mec="k", mew=0.6,
                             animated=True)[0]
            label = ax.text2D(0.02, 0.90, f"{kind} {name}, t = {t_e:.4g}",
                              transform=ax.transAxes, fontsize=9,
                              color=EVENT_COLOURS[kind], animated=True)
            self.marks.append((t_e, marker, label))
        times = frames.times
        self.span = MARK_FRAMES * (float(np.median(np.diff(times))) if len(times) > 1
                                   else 0.0)

    def draw(self, k: int) -> None:
        """Draw frame ``k``'s planes, rings and event markers."""
        ax, times = self.frames.ax, self.frames.times
        j = max(int(np.searchsorted(self.t, times[k], side="right")) - 1, 0)
        active = [r for r in range(len(self.data.rows)) if self.data.active[j, r] > 0.5]
        for r, (poly, label) in self.planes.items():
            on = r in active
            poly.set_facecolor((1.0, 0.5, 0.05, 0.35) if on else (0.5, 0.5, 0.5, 0.18))
            poly.set_edgecolor(ACTIVE_COLOUR if on else "0.4")
            poly.do_3d_projection()
            ax.draw_artist(poly)
            ax.draw_artist(label)
        ringed = sorted({b for r in active for b in self.data.points.get(r, [])})
        here = self.frames.origins[k, ringed].reshape(-1, 3)
        self.rings.set_data_3d(here[:, 0], here[:, 1], here[:, 2])
        ax.draw_artist(self.rings)
        tk = times[k]
        slack = 1e-9 * max(1.0, abs(tk))
        shown = [m for m in self.marks if tk - self.span < m[0] - slack <= tk]
        for _, marker, _ in shown:
            ax.draw_artist(marker)
        if shown:
            ax.draw_artist(shown[-1][2])

    def swatches(self) -> list[str]:
        """The colours beyond the last frame's (for a GIF's palette)."""
        return [*EVENT_COLOURS.values(), ACTIVE_COLOUR]


def _plane_corners(a: np.ndarray, d: float, limits: np.ndarray) -> np.ndarray | None:
    """Four corners of the plane a . X + d = 0 over the view's box (``limits``, shape
    (3, 2)): solved for its steepest axis at the corners of the other two's limits;
    None when the plane misses the box."""
    k = int(np.argmax(np.abs(a)))
    i, j = [m for m in range(3) if m != k]
    corners = []
    for u, v in ((0, 0), (1, 0), (1, 1), (0, 1)):
        X = np.zeros(3)
        X[i], X[j] = limits[i, u], limits[j, v]
        X[k] = -(d + a[i] * X[i] + a[j] * X[j]) / a[k]
        corners.append(X)
    corners = np.array(corners)
    if np.all(corners[:, k] < limits[k, 0]) or np.all(corners[:, k] > limits[k, 1]):
        return None
    corners[:, k] = np.clip(corners[:, k], *limits[k])
    return corners
