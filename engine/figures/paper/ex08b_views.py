"""Figures 6, 7 and 9: 3-D views (q2, q3, q2_dot or q3_dot) of Example 8B orbits in q-space,
near the stable ring and the unstable origin (Figs. 6, 7) and around the unstable ring
(Fig. 9). The ring and the origin are coloured by the verdicts of `cdyn equilibria`; the
8B geometry (ring, energy, run checks) is :mod:`.ex08b`'s.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import (
    CRITICAL_LEVEL_TOL,
    PAPER,
    VERDICT_LABELS,
    Options,
    Run,
    equilibria_source,
    equilibrium_marker,
    make_meta,
    marker_handle,
    new_figure,
    save_png,
    split_inputs,
    verdict_colour,
)
from cdyn.engine.figures.paper.ex08b import check_8b, energy_8b, ring_and_origin, vstar


class Orbit(Enum):
    """What an orbit of the 3-D views is (its legend label is made separately)."""

    HETEROCLINIC = "heteroclinic"
    PERIODIC = "periodic"
    OPEN = "open"
    HOMOCLINIC = "homoclinic"
    #: Fig. 7's copy of the Fig. 6 orbit (no angular momentum), drawn grey for comparison.
    FIG6_NEAR_RING = "fig6 near ring"
    NEAR_RING = "near ring"


CLAIM_FIG6 = ("Fig. 6 (k1 = 2, k = -4, rho = 2, theta0 = pi/6, eps1 = 0.2, 16 s): the orbit "
              "starting near the stable ring (green) is periodic and stays near its start; the "
              "orbits leaving the unstable origin are homoclinic, on the energy level 0 of the "
              "equation before Fig. 6; the blue one is a straight line in view (a).")
CLAIM_FIG7 = ("Fig. 7 (as Fig. 6 with eps2 = 0.02): the orbit starting near the same point "
              "spirals along the ring and moves perceptibly within 16 s, although the ring is "
              "stable with respect to x, x_dot and theta_dot.")
CLAIM_FIG9 = ("Fig. 9 (k = 4, k1 = -2): two pairs of diametrically opposite points on the "
              "unstable ring, each joined by two heteroclinic orbits (red) with a periodic "
              "orbit inside (green, cyan), and an open orbit (blue) outside the loops in the "
              "plane of the green orbit.")


def _plane_angle(run: Run) -> float:
    if "theta0" in run.parameters:
        return run.param("theta0")
    return math.atan2(run.coord("x3")[0], run.coord("x2")[0])


def _orbits3d(plot: str, inputs, output, options, fig_no: int) -> str:
    opts = Options(plot, options, {"views": "q2_dot,q3_dot", "box": "3"})
    runs, (doc,) = split_inputs(plot, inputs, runs=(1, None), equilibria=(1, 1))
    k1, k, rho = check_8b(plot, runs)
    if (fig_no == 9) != (k > 0):
        raise UsageError(f"plot {plot}: Fig. {fig_no} needs k {'> 0' if fig_no == 9 else '< 0'}"
                         f" (got k = {k:g})")
    circle, ring_at, origin, radius = ring_and_origin(plot, doc, rho)
    views = [v.strip() for v in opts.text("views").split(",") if v.strip()]
    if not views or any(v not in ("q2_dot", "q3_dot") for v in views):
        raise UsageError(f"plot {plot}: option views: a comma list of q2_dot, q3_dot")
    box = opts.number("box")
    h_star = 0.0 if k < 0 else float(vstar(radius, k1, k))
    rows = []
    plane_colours: dict[float, str] = {}
    homoclinic_colours = iter(["magenta", "tab:red", "tab:blue", "darkorange", "olive"] * 4)
    periodic_colours = iter(["tab:green", "tab:cyan", "olive", "teal"] * 4)
    for r in runs:
        energy = energy_8b(r, k1, k)
        h0 = float(energy[0])
        on_level = abs(h0 - h_star) < CRITICAL_LEVEL_TOL * max(1.0, abs(h_star))
        q2, q3, v2, v3 = r.coord("x2"), r.coord("x3"), r.vel("x2"), r.vel("x3")
        rad = np.hypot(q2, q3)
        ang_mom = q2 * v3 - q3 * v2
        theta = _plane_angle(r)
        key = round(math.remainder(theta, math.pi), 9)  # the plane theta ~ theta + pi
        s0 = q2[0] * math.cos(theta) + q3[0] * math.sin(theta)
        ls = "-"
        if fig_no == 9:
            deg = f"theta0 = {math.degrees(theta) % 180:.0f} deg"
            if on_level and float(rad.max()) <= radius * (1 + 1e-3):
                orbit, kind, colour = (Orbit.HETEROCLINIC,
                                       f"heteroclinic (h = h* = {h_star:.4g})", "tab:red")
            elif h0 < h_star:
                orbit, kind, colour = Orbit.PERIODIC, f"periodic, {deg}", next(periodic_colours)
            else:
                orbit, kind, colour = Orbit.OPEN, f"open, {deg}", "tab:blue"
        elif on_level:
            if key not in plane_colours:
                plane_colours[key] = next(homoclinic_colours)
            colour = plane_colours[key]
            ls = "-" if s0 >= 0 else "--"
            orbit = Orbit.HOMOCLINIC
            kind = f"homoclinic (h = 0), theta0 = {math.degrees(theta) % 180:.0f} deg"
        elif fig_no == 7 and float(np.max(np.abs(ang_mom))) < 1e-12:
            orbit, kind, colour = (Orbit.FIG6_NEAR_RING, "Fig. 6 orbit near the ring (eps2 = 0)",
                                   "0.55")
        else:
            orbit, kind, colour = Orbit.NEAR_RING, "orbit near the ring", "tab:green"
            if fig_no == 7 and "eps2" in r.parameters:
                kind += f" (eps2 = {r.param('eps2'):g})"
        ang = np.unwrap(np.arctan2(q3, q2))
        rows.append({
            "run": r, "orbit": orbit, "kind": kind, "colour": colour, "ls": ls, "h0": h0,
            "theta0": theta, "max_abs_h_drift": float(np.max(np.abs(energy - h0))),
            "angular_momentum": float(ang_mom[0]),
            "radius_range": [float(rad.min()), float(rad.max())],
            "x_range": [float(rad.min() - rho), float(rad.max() - rho)],
            "swept_angle_deg": float(np.degrees(ang[-1] - ang[0])),
            "start": [float(q2[0]), float(q3[0])], "t_end": float(r.t[-1])})

    near = [row for row in rows if row["orbit"] in (Orbit.NEAR_RING, Orbit.FIG6_NEAR_RING)]
    zoom = fig_no == 7 and bool(near)
    if zoom:
        q2s = np.concatenate([row["run"].coord("x2") for row in near])
        q3s = np.concatenate([row["run"].coord("x3") for row in near])
        lo2, hi2 = float(q2s.min()) - 0.15, float(q2s.max()) + 0.15
        lo3, hi3 = float(q3s.min()) - 0.15, float(q3s.max()) + 0.15
    else:
        lo2 = lo3 = -box
        hi2 = hi3 = box

    def clip(a, b, c):
        out = np.array([a, b, c], dtype=float)
        bad = (out[0] < lo2) | (out[0] > hi2) | (out[1] < lo3) | (out[1] > hi3) | (
            np.abs(out[2]) > (box + 1 if not zoom else np.inf))
        out[:, bad] = np.nan
        return out

    th = np.linspace(0, 2 * np.pi, 721)
    ring = ring_at(th)
    fig = new_figure((6.6 * len(views), 6.4))
    ring_colour = verdict_colour(circle["verdict"])
    for j, view in enumerate(views):
        ax = fig.add_subplot(1, len(views), j + 1, projection="3d")
        ax.plot(*clip(ring["x2"], ring["x3"], np.zeros_like(th)), color=ring_colour, lw=2.5,
                label=f"ring of equilibria ({VERDICT_LABELS[circle['verdict']]})")
        labelled = set()
        for row in rows:
            r = row["run"]
            vel = r.vel("x2" if view == "q2_dot" else "x3")
            lab = row["kind"]
            ax.plot(*clip(r.coord("x2"), r.coord("x3"), vel), color=row["colour"],
                    ls=row["ls"], lw=1.4, label=None if lab in labelled else lab)
            labelled.add(lab)
            ax.scatter([r.coord("x2")[0]], [r.coord("x3")[0]], [vel[0]], color=row["colour"],
                       s=30, depthshade=False)
            if fig_no == 9 and row["orbit"] is Orbit.HETEROCLINIC:
                a = math.atan2(row["start"][1], row["start"][0])
                for ang in (a, a + math.pi):
                    ax.scatter([radius * math.cos(ang)], [radius * math.sin(ang)], [0.0],
                               color=ring_colour, s=45, edgecolors="k", depthshade=False)
        origin_label, origin_ld = None, False
        if not zoom:
            origin_label, _, origin_ld = equilibrium_marker(ax, 0.0, 0.0, origin, size=50, zs=0.0)
        ax.set_xlim(lo2, hi2)
        ax.set_ylim(lo3, hi3)
        ax.set_xlabel("q2")
        ax.set_ylabel("q3")
        ax.set_zlabel(view)
        ax.set_title(f"view ({'ab'[j]}): vertical axis {view}" + (", zoomed on the orbit"
                                                                   if zoom else ""), fontsize=10)
        ax.view_init(elev=24, azim=-60 if j == 0 else -30)
        if j == 0:
            from matplotlib.lines import Line2D

            handles, labels = ax.get_legend_handles_labels()
            if origin_label is not None:
                handles.append(marker_handle(verdict_colour(origin["verdict"]), origin_ld,
                                             size=7))
                labels.append(f"origin: {origin_label}")
            handles.append(Line2D([], [], ls="", marker="o", ms=6, color="0.3"))
            labels.append("start of each orbit")
            ax.legend(handles, labels, loc="upper left", fontsize=7)
    what = {6: "orbits near the stable ring and the unstable origin",
            7: "the spiral orbit near the ring (eps2 = 0.02)",
            9: "heteroclinic structure around the unstable ring"}[fig_no]
    fig.suptitle(f"{PAPER}, Fig. {fig_no}: Example 8B, {what}; k1 = {k1:g}, k = {k:g}, "
                 f"rho = {rho:g}", fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.04, top=0.9, wspace=0.08)
    measured = {"k": k, "k1": k1, "rho": rho, "h_star": h_star,
                "ring_verdict": circle["verdict"], "origin_verdict": origin["verdict"],
                "orbits": [{key: v for key, v in row.items()
                            if key not in ("run", "orbit", "colour", "ls")} for row in rows]}
    kinds: dict[str, int] = {}
    for row in rows:
        kinds[row["kind"]] = kinds.get(row["kind"], 0) + 1
    measured["orbit_classes"] = kinds
    spiral = [row for row in rows if row["orbit"] is Orbit.NEAR_RING]
    if fig_no == 7 and spiral:
        s = spiral[0]
        measured["spiral_swept_angle_deg"] = s["swept_angle_deg"]
        measured["spiral_x_range"] = s["x_range"]
        caption = (f"Fig. 7: the orbit near the ring sweeps {s['swept_angle_deg']:.1f} deg "
                   f"around it in {s['t_end']:g} s with x in [{s['x_range'][0]:.3f}, "
                   f"{s['x_range'][1]:.3f}]")
    else:
        caption = (f"Fig. {fig_no}: " + ", ".join(f"{n} {kind}" for kind, n in kinds.items())
                   + f"; ring {circle['verdict']}, origin {origin['verdict']}")
    claim = {6: CLAIM_FIG6, 7: CLAIM_FIG7, 9: CLAIM_FIG9}[fig_no]
    save_png(fig, output, plot, make_meta(
        plot, f"Fig. {fig_no}", caption, f"3-D views (q2, q3, {'/'.join(views)}) of Example 8B: "
        f"{what}", claim, measured,
        [r.describe() for r in runs] + [equilibria_source(doc, {"k1": k1, "k": k})]))
    return caption


def fig06(inputs, output, options) -> str:
    """Fig. 6: 3-D views of Example 8B orbits near the stable ring and the origin."""
    return _orbits3d("fig06", inputs, output, options, 6)


def fig07(inputs, output, options) -> str:
    """Fig. 7: 3-D views of the Example 8B orbit spiralling along the ring (eps2 = 0.02)."""
    return _orbits3d("fig07", inputs, output, options, 7)


def fig09(inputs, output, options) -> str:
    """Fig. 9: 3-D structure of Example 8B orbits around the unstable ring (k > 0 > k1)."""
    return _orbits3d("fig09", inputs, output, options, 9)
