"""Figures 10 and 11: maps of equilibrium sets coloured by their stability, read from
`cdyn equilibria` documents (Example 11: the z-axis and the line L in the y-z plane;
Example 12: the nine lines parallel to the x2-axis and the unconstrained equilibria)."""

from __future__ import annotations

import math

import numpy as np

from cdyn.engine.analysis.verdicts import (
    ASYMPTOTIC,
    INCONCLUSIVE,
    STABLE,
    STABLE_VERDICTS,
    UNSTABLE,
)
from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import (
    PAPER,
    VERDICT_LABELS,
    Options,
    equilibria_source,
    isolated_points,
    make_meta,
    new_figure,
    save_png,
    set_parametrization,
    split_inputs,
    verdict_colour,
)

#: Unstable stretches dashed and thin, undecided ones solid, stable ones solid and widest
#: (readable without colour).
LINESTYLES = {UNSTABLE: "--", INCONCLUSIVE: "-", STABLE: "-", ASYMPTOTIC: "-"}
WIDTHS = {UNSTABLE: 1.6, INCONCLUSIVE: 2.6, STABLE: 3.2, ASYMPTOTIC: 3.2}

CLAIM_FIG10 = ("Fig. 10: the z-axis and the line L (z = 1/8 - 7y/4; intercepts y = 1/14, "
               "z = 1/8) are the equilibria of Example 11. L is unstable for y < 0 and "
               "y > 8(1 + sqrt(1 + 1/56)) ~ 16.071; between a (on the z-axis, ordinate 1/8) "
               "and b (abscissa 16.071) the Main Result cannot decide (four purely imaginary "
               "roots). The paper calls the z-axis unstable.")
CLAIM_FIG11 = ("Fig. 11: nine lines of nonisolated equilibria parallel to the x2-axis, one "
               "through each of the nine equilibria of the unconstrained system (x1 in {0, "
               "+-sqrt(k1)}, x3 in {0, +-sqrt(k3)}); all unstable except the stretch "
               "-c3/k2 < x2 < c1/k2 of the x2-axis line (conditionally stable, Eq. 189); of the "
               "unconstrained equilibria only the origin is stable.")


def _segments(entry: dict, lo: float, hi: float):
    """(from, to, verdict) pieces of a one-parameter set within [lo, hi]."""
    regions = entry.get("regions") or [{"from": None, "to": None, "verdict": entry["verdict"]}]
    out = []
    for reg in regions:
        a = lo if reg["from"] is None else max(lo, float(reg["from"]))
        b = hi if reg["to"] is None else min(hi, float(reg["to"]))
        if b > a:
            out.append((a, b, reg["verdict"]))
    return out


def _continua(doc: dict, plot: str):
    sets = [s for s in doc["sets"] if s.get("kind") == "continuum"]
    for s in sets:
        if s.get("parametrization") is None:
            raise UsageError(f"plot {plot}: {doc['_path']}: set {s.get('equations')} has no "
                             f"symbolic parametrization")
    return sets


def _solve_zero(expr, symbol) -> list[float]:
    import sympy as sp

    with np.errstate(all="ignore"):
        sols = sp.solve(sp.Eq(expr, 0), symbol)
    return [float(v) for v in sols if v.is_real]


def fig10(inputs, output, options) -> str:
    """Fig. 10: Example 11 equilibrium lines in the y-z plane, coloured by stability."""
    plot = "fig10"
    opts = Options(plot, options, {"ylim": "-4,20", "zlim": "-36,8"})
    _, (doc,) = split_inputs(plot, inputs, runs=(0, 0), equilibria=(1, 1))
    if doc.get("n") != 3 or doc.get("u") != 1:
        raise UsageError(f"plot {plot}: {doc['_path']}: expected the equilibria of Example 11 "
                         f"(n = 3, one nonholonomic constraint)")
    sets = _continua(doc, plot)
    if len(sets) != 2:
        raise UsageError(f"plot {plot}: {doc['_path']}: expected two lines of equilibria, got "
                         f"{len(sets)}")
    ylim, zlim = opts.numbers("ylim", 2), opts.numbers("zlim", 2)
    fig = new_figure((8.5, 7.5))
    ax = fig.add_subplot()
    inset = ax.inset_axes([0.55, 0.55, 0.42, 0.4])
    seen = {}
    measured = {"sets": []}
    line_l = None
    for s in sets:
        par = set_parametrization(s, plot)
        if not {"y", "z"} <= set(par.exprs):
            raise UsageError(f"plot {plot}: {doc['_path']}: sets must be in (x, y, z)")
        rng = {"y": ylim, "z": zlim}.get(par.name, (-50.0, 50.0))
        segs = _segments(s, *rng)
        for a, b, verdict in segs:
            ts = np.linspace(a, b, 200)
            pts = par(ts)
            for axis in (ax, inset):
                axis.plot(pts["y"], pts["z"], color=verdict_colour(verdict),
                          ls=LINESTYLES[verdict], lw=WIDTHS[verdict],
                          label=None if verdict in seen else VERDICT_LABELS[verdict])
            seen[verdict] = True
        row = {"equations": s["equations"], "parameter": par.name, "verdict": s["verdict"],
               "regions": [{"from": r["from"], "to": r["to"], "verdict": r["verdict"]}
                           for r in s.get("regions") or []]}
        measured["sets"].append(row)
        if par.name == "y" and s.get("regions"):
            line_l = (s, par)
        elif par.name == "z":
            measured["z_axis_verdict"] = s["verdict"]
            at = par(zlim[0] + 0.4 * (zlim[1] - zlim[0]))
            ax.annotate(f"z-axis: char. polynomial {s['characteristic_polynomial']},\n"
                        f"cdyn: {s['verdict']} (the paper: unstable)",
                        (float(at["y"]), float(at["z"])), xytext=(8, 0),
                        textcoords="offset points", fontsize=8, va="center")
    if line_l is None:
        raise UsageError(f"plot {plot}: {doc['_path']}: no line L parametrized by y with "
                         f"stability regions")
    s, par = line_l
    undecided = [r for r in s["regions"] if r["verdict"] == INCONCLUSIVE]
    if len(undecided) != 1 or undecided[0]["from"] is None or undecided[0]["to"] is None:
        raise UsageError(f"plot {plot}: {doc['_path']}: expected one bounded undecided stretch "
                         f"on L")
    ya, yb = float(undecided[0]["from"]), float(undecided[0]["to"])
    za, zb = float(par(ya)["z"]), float(par(yb)["z"])
    y_int = _solve_zero(par.exprs["z"], par.symbol)
    z_int = float(par(0.0)["z"])
    for axis in (ax, inset):
        axis.plot([ya], [za], "o", color="k", ms=6, zorder=6)
        axis.plot([yb], [zb], "o", color="k", ms=6, zorder=6)
    ax.annotate(f"a = ({ya:.4g}, {za:.4g})", (ya, za), xytext=(12, 6), textcoords="offset "
                "points", fontsize=9)
    ax.annotate(f"b = ({yb:.5g}, {zb:.5g})", (yb, zb), xytext=(-40, -18),
                textcoords="offset points", fontsize=9)
    inset.annotate("a", (ya, za), xytext=(6, 4), textcoords="offset points", fontsize=9)
    if y_int:
        inset.plot([y_int[0]], [0.0], "s", color="k", ms=4)
        inset.annotate(f"y-intercept {y_int[0]:.4g}", (y_int[0], 0.0), xytext=(6, 6),
                       textcoords="offset points", fontsize=8)
    inset.annotate(f"z-intercept {z_int:.4g}", (0.0, z_int), xytext=(6, -12),
                   textcoords="offset points", fontsize=8)
    inset.set_xlim(-0.1, 0.2)
    inset.set_ylim(-0.1, 0.2)
    inset.axhline(0, color="grey", lw=0.5)
    inset.grid(True, alpha=0.3)
    inset.set_title("near the origin", fontsize=8)
    inset.tick_params(labelsize=7)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlim(*ylim)
    ax.set_ylim(*zlim)
    ax.set_xlabel("y")
    ax.set_ylabel("z")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize=8, title="colour = cdyn equilibria verdict",
              title_fontsize=8)
    ax.set_title(f"{PAPER}, Fig. 10: Example 11, equilibria in the y-z plane (x = 0)",
                 fontsize=11)
    measured.update({
        "a": [ya, za], "b": [yb, zb], "y_intercept": y_int[0] if y_int else None,
        "z_intercept": z_int, "predicted_b": 8 * (1 + math.sqrt(1 + 1 / 56)),
        "predicted_a_z": 1 / 8, "predicted_y_intercept": 1 / 14,
        "L_regions": [[r["from"], r["to"], r["verdict"]] for r in s["regions"]]})
    caption = (f"Fig. 10: L undecided for {ya:.4g} < y < {yb:.6g} (a = ({ya:.4g}, {za:.4g}), "
               f"b = ({yb:.6g}, {zb:.5g})), unstable outside; z-axis "
               f"{measured.get('z_axis_verdict', '?')}")
    save_png(fig, output, plot, make_meta(
        plot, "Fig. 10", caption, "the equilibrium lines of Example 11 (the z-axis and L) in "
        "the y-z plane with their unstable, undecided and stable stretches and the points "
        "a, b", CLAIM_FIG10, measured, [equilibria_source(doc)]))
    return caption


def fig11(inputs, output, options) -> str:
    """Fig. 11: Example 12, the nine lines of equilibria and the unconstrained equilibria."""
    plot = "fig11"
    opts = Options(plot, options, {"x2lim": "-3,3", "x1lim": "-2,2", "x3lim": "-3,3"})
    _, docs = split_inputs(plot, inputs, runs=(0, 0), equilibria=(2, 2))
    constrained = [d for d in docs if d.get("m", 0) > 0]
    free = [d for d in docs if d.get("m", 0) == 0]
    if len(constrained) != 1 or len(free) != 1:
        raise UsageError(f"plot {plot}: expected the equilibria of Example 12 with the "
                         f"constraint and without it (m = 0)")
    con, unc = constrained[0], free[0]
    lines = _continua(con, plot)
    points = isolated_points(unc)
    if con.get("n") != 3 or not lines or not points:
        raise UsageError(f"plot {plot}: expected lines of equilibria in {con['_path']} and "
                         f"isolated equilibria in {unc['_path']}")
    x2lim, x1lim, x3lim = (opts.numbers(k, 2) for k in ("x2lim", "x1lim", "x3lim"))
    fig = new_figure((10, 8))
    ax = fig.add_subplot(projection="3d")
    xx, zz = np.meshgrid(np.array(x1lim), np.array(x3lim))
    ax.plot_surface(xx, np.zeros_like(xx), zz, color="grey", alpha=0.18, linewidth=0)
    seen = {}
    rows = []
    for s in lines:
        par = set_parametrization(s, plot)
        if par.name != "x2" or set(par.exprs) != {"x1", "x2", "x3"}:
            raise UsageError(f"plot {plot}: {con['_path']}: expected lines parametrized by x2")
        base = par(0.0)
        x1, x3 = float(base["x1"]), float(base["x3"])
        for a, b, verdict in _segments(s, *x2lim):
            ts = np.linspace(a, b, 50)
            pts = par(ts)
            ax.plot(pts["x1"], pts["x2"], pts["x3"], color=verdict_colour(verdict),
                    ls=LINESTYLES[verdict], lw=WIDTHS[verdict],
                    label=None if ("line", verdict) in seen else
                    f"equilibrium lines: {VERDICT_LABELS[verdict]}")
            seen[("line", verdict)] = True
        match = [p for p in points if abs(p["point"]["x1"] - x1) < 1e-9
                 and abs(p["point"]["x3"] - x3) < 1e-9]
        rows.append({"x1": x1, "x3": x3, "verdict": s["verdict"],
                     "regions": [[r["from"], r["to"], r["verdict"]]
                                 for r in s.get("regions") or []],
                     "through_unconstrained_equilibrium": bool(match)})
    pts_out = []
    for p in points:
        pt = p["point"]
        colour = verdict_colour(p["verdict"])
        ax.scatter([pt["x1"]], [pt["x2"]], [pt["x3"]], s=90, color=colour, edgecolors="k",
                   depthshade=False,
                   label=None if ("point", p["verdict"]) in seen else
                   f"unconstrained equilibria: {VERDICT_LABELS[p['verdict']]}")
        seen[("point", p["verdict"])] = True
        pts_out.append({**pt, "verdict": p["verdict"]})
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_zlabel("x3")
    ax.set_xlim(*x1lim)
    ax.set_ylim(*x2lim)
    ax.set_zlim(*x3lim)
    ax.view_init(elev=20, azim=-50)
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    handles.append(Patch(color="grey", alpha=0.3))
    labels.append("the (x1, x3)-plane")
    ax.legend(handles, labels, loc="upper left", fontsize=8,
              title="colour = cdyn equilibria verdict", title_fontsize=8)
    ax.set_title(f"{PAPER}, Fig. 11: Example 12, nine lines of equilibria and the "
                 f"unconstrained equilibria", fontsize=11)
    stable = [(r["x1"], r["x3"], reg[0], reg[1]) for r in rows for reg in r["regions"]
              if reg[2] in STABLE_VERDICTS]
    measured = {"n_lines": len(rows), "n_unconstrained_equilibria": len(pts_out),
                "lines": rows, "unconstrained_equilibria": pts_out,
                "lines_through_unconstrained_equilibria":
                    sum(r["through_unconstrained_equilibrium"] for r in rows),
                "stable_stretches": [{"x1": a, "x3": b, "x2_from": lo, "x2_to": hi}
                                     for a, b, lo, hi in stable],
                "stable_unconstrained": [p for p in pts_out
                                         if p["verdict"] in STABLE_VERDICTS]}
    stretch = ", ".join(f"x2 in ({lo:g}, {hi:g}) on x1 = {a:g}, x3 = {b:g}"
                        for a, b, lo, hi in stable) or "none"
    caption = (f"Fig. 11: {len(rows)} lines ({measured['lines_through_unconstrained_equilibria']}"
               f" through unconstrained equilibria), {len(pts_out)} unconstrained equilibria "
               f"({len(measured['stable_unconstrained'])} stable); stable stretch: {stretch}")
    save_png(fig, output, plot, make_meta(
        plot, "Fig. 11", caption, "the nine lines of constrained equilibria of Example 12 "
        "(parallel to the x2-axis) and the nine equilibria of the unconstrained system, "
        "coloured by stability", CLAIM_FIG11, measured,
        [equilibria_source(con), equilibria_source(unc)]))
    return caption
