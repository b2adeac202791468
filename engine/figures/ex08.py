"""Figures 4-9: Example 8, the parabola (8A, 2-DOF) and the paraboloid with a ring of
equilibria (8B, 3-DOF).

Fig. 4 is the (x2, x2_dot) phase portrait of 8A from several runs. Figs. 5 and 8 are the
(x, x_dot) portraits of 8B in a plane theta = theta0 through the x1 axis (Eq. 144): runs
start in that plane with theta_dot = 0 and, since the angular momentum (138) is conserved
(k2 = k3), stay in it. There rho + x is the signed distance from the axis,
s = q2 cos(theta0) + q3 sin(theta0) (|s| = sqrt(q2**2 + q3**2); s < 0 is the half-plane
theta0 + pi), so the origin is at x = -rho and the ring cuts the plane at x = 0 and
x = -2 rho. Figs. 6, 7 and 9 are 3-D views of 8B orbits in q-space. Orbits are coloured
by their energy level h (Eq. 145) against the critical level of the unstable equilibria;
the equilibria and the ring are coloured by the verdicts of `cdyn equilibria`.
"""

from __future__ import annotations

import math

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import (
    LD_STABLE_LABEL,
    PAPER,
    VERDICT_LABELS,
    Options,
    Run,
    equilibria_source,
    isolated_points,
    lagrange_dirichlet_stable,
    make_meta,
    new_figure,
    require_ok,
    save_png,
    set_parametrization,
    split_inputs,
    verdict_colour,
)

PALETTE = ["tab:blue", "tab:purple", "tab:cyan", "tab:olive", "tab:brown", "tab:pink",
           "tab:gray", "navy"]
H_TOL = 1e-7  # |h - h*| below which an orbit counts as lying on the critical level

CLAIM_FIG4 = ("Fig. 4: the constrained system (126) has the origin and, for k1 k2 < 0, two more "
              "equilibria x2 = +-sqrt(-2 k2/k1). (a) k1 = -1, k2 = 1: the origin is stable "
              "(although the unconstrained system is unstable) and the two others unstable; "
              "(b) k1 = 1, k2 = -1: the origin is unstable and the two others stable. Stable "
              "equilibria green, unstable red.")
CLAIM_FIG5 = ("Fig. 5 (k = -4, k1 = 2, rho = 2): in the (x, x_dot) plane the unstable origin is at "
              "(-2, 0) (red) and the stable ring cuts the plane at (-4, 0) and (0, 0) (green); "
              "two homoclinic loops on the level h = 0 of Eq. (145), the right one over "
              "-rho < x <= (sqrt(2) - 1) rho, the left one over -(sqrt(2) + 1) rho < x <= -rho; "
              "periodic orbits inside (h < 0), open orbits outside (h > 0).")
CLAIM_FIG8 = ("Fig. 8 (k = 4, k1 = -2, rho = 2): the stable origin at (-2, 0) (green), the "
              "unstable ring at (-4, 0) and (0, 0) (red); two heteroclinic orbits (red) join "
              "them on the level h* = -k**2/(2 k1) = 4 and enclose periodic orbits (cyan); "
              "orbits entering the ring points green, leaving black.")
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


# --- Example 8A ---------------------------------------------------------------------------
def _energy_8a(run: Run, k1: float, k2: float) -> np.ndarray:
    x1, x2 = run.coord("x1"), run.coord("x2")
    v1, v2 = run.vel("x1"), run.vel("x2")
    return (v1 ** 2 + v2 ** 2) / 2 + (k1 * x1 ** 2 + k2 * x2 ** 2) / 2


def _same_params(plot: str, runs: list[Run], keys: tuple[str, ...]) -> dict:
    ref = {k: runs[0].param(k) for k in keys}
    for r in runs[1:]:
        for k in keys:
            if abs(r.param(k) - ref[k]) > 1e-12 * max(1.0, abs(ref[k])):
                raise UsageError(f"plot {plot}: {r.path.name} has {k} = {r.param(k):g}, "
                                 f"{runs[0].path.name} has {ref[k]:g}; one figure, one system")
    return ref


def _eq_marker(ax, x, y, entry, size=70, zs=None):
    colour = verdict_colour(entry["verdict"])
    ld = entry["verdict"] == "inconclusive" and lagrange_dirichlet_stable(entry)
    kwargs = {"s": size, "color": colour, "zorder": 5,
              "edgecolors": "tab:green" if ld else "k", "linewidths": 2.5 if ld else 0.8}
    if zs is not None:
        ax.scatter([x], [y], [zs], depthshade=False, **kwargs)
    else:
        ax.scatter([x], [y], **kwargs)
    return (LD_STABLE_LABEL if ld else VERDICT_LABELS[entry["verdict"]]), colour, ld


def _verdict_legend(ax, seen: dict, **kwargs):
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="", marker="o", ms=8, color=colour,
                      markeredgecolor="tab:green" if ld else "k",
                      markeredgewidth=2.5 if ld else 0.8) for (colour, ld) in seen.values()]
    return ax.legend(handles, list(seen), **kwargs)


def fig04(inputs, output, options) -> str:
    """Fig. 4(a)/(b): (x2, x2_dot) phase portrait of Example 8A with coloured equilibria."""
    plot = "fig04"
    opts = Options(plot, options, {"xlim": "-3,3", "ylim": "-2,2"})
    runs, (doc,) = split_inputs(plot, inputs, runs=(1, None), equilibria=(1, 1))
    for r in runs:
        if r.names != ["x1", "x2"] or r.holonomic is None:
            raise UsageError(f"plot {plot}: {r.path}: expected a run of Example 8A "
                             f"(coordinates [x1, x2], constraint x1 = x2**2/2)")
        require_ok(r, plot)
    par = _same_params(plot, runs, ("k1", "k2"))
    k1, k2 = par["k1"], par["k2"]
    points = isolated_points(doc)
    if doc.get("n") != 2 or doc.get("h") != 1 or not points:
        raise UsageError(f"plot {plot}: {doc['_path']}: expected the equilibria of Example 8A")
    for e in points:
        x2 = e["point"]["x2"]
        if abs(x2) > 1e-9 and abs(x2 ** 2 + 2 * k2 / k1) > 1e-6:
            raise UsageError(f"plot {plot}: {doc['_path']}: equilibrium x2 = {x2:g} does not "
                             f"belong to k1 = {k1:g}, k2 = {k2:g} (run the equilibria with the "
                             f"runs' parameters)")
    panel = {(-1.0, 1.0): "(a)", (1.0, -1.0): "(b)"}.get((k1, k2), "")
    unstable_levels = [(k1 * e["point"]["x1"] ** 2 + k2 * e["point"]["x2"] ** 2) / 2
                       for e in points if e["verdict"] == "conditionally unstable"]
    e_sep = unstable_levels[0] if unstable_levels else None

    xlim, ylim = opts.numbers("xlim", 2), opts.numbers("ylim", 2)
    fig = new_figure((8, 6.5))
    ax = fig.add_subplot()
    classes = {"separatrix": 0, "inside": 0, "outside": 0}
    drift = 0.0
    styles = {}
    for r in runs:
        energy = _energy_8a(r, k1, k2)
        drift = max(drift, float(np.max(np.abs(energy - energy[0]))))
        level = float(energy[0])
        if e_sep is not None and abs(level - e_sep) < H_TOL * max(1.0, abs(e_sep)):
            kind, colour, lw = "separatrix", "tab:red", 1.8
        elif e_sep is not None and level > e_sep:
            kind, colour, lw = "outside", "k", 0.9
        else:
            kind, colour, lw = "inside", PALETTE[classes["inside"] % len(PALETTE)], 1.1
        classes[kind] += 1
        label = {"separatrix": f"separatrix orbits, E = {e_sep if e_sep is not None else 0:.4g}",
                 "outside": "orbits outside the separatrices",
                 "inside": "periodic orbits inside"}[kind]
        ax.plot(r.coord("x2"), r.vel("x2"), color=colour, lw=lw,
                label=None if label in styles else label)
        styles[label] = colour
        ax.plot(r.coord("x2")[0], r.vel("x2")[0], ".", color=colour, ms=4)
    seen = {}
    eq_out = []
    for e in points:
        label, colour, ld = _eq_marker(ax, e["point"]["x2"], 0.0, e)
        seen[label] = (colour, ld)
        eq_out.append({"x1": e["point"]["x1"], "x2": e["point"]["x2"], "verdict": e["verdict"],
                       "colour": colour, "lagrange_dirichlet_stable": ld})
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("q2 = x2")
    ax.set_ylabel("q2_dot = x2_dot")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{PAPER}, Fig. 4{panel}: Example 8A phase portrait, k1 = {k1:g}, k2 = {k2:g}",
                 fontsize=11)
    first = ax.legend(loc="upper right", fontsize=8, title="orbits (cdyn runs)",
                      title_fontsize=8)
    ax.add_artist(first)
    _verdict_legend(ax, seen, loc="lower right", fontsize=8,
                    title="equilibria (colour = cdyn equilibria verdict)", title_fontsize=8)
    measured = {"k1": k1, "k2": k2, "equilibria": eq_out, "n_equilibria": len(eq_out),
                "separatrix_energy": e_sep, "orbit_classes": classes,
                "max_energy_drift": drift}
    verdicts = ", ".join(f"x2={e['x2']:.4g}: {e['verdict']}" for e in eq_out)
    caption = f"Fig. 4{panel} k1 = {k1:g}, k2 = {k2:g}: {len(runs)} orbits; {verdicts}"
    save_png(fig, output, plot, make_meta(
        plot, f"Fig. 4{panel}", caption, "(q2, q2_dot) = (x2, x2_dot) phase portrait of "
        "Example 8A from several runs; equilibria coloured by their cdyn verdict", CLAIM_FIG4,
        measured, [r.describe() for r in runs] + [equilibria_source(doc, par)]))
    return caption


# --- Example 8B ---------------------------------------------------------------------------
def _k_of(run: Run) -> tuple[float, float]:
    """(k1, k) of an 8B run (spec parameter k, or k2 = k3)."""
    k1 = run.param("k1")
    if "k" in run.parameters:
        return k1, run.param("k")
    k2, k3 = run.param("k2"), run.param("k3")
    if abs(k2 - k3) > 1e-12 * max(1.0, abs(k2)):
        raise UsageError(f"{run.path}: Example 8B figures need k2 = k3 (got {k2:g}, {k3:g})")
    return k1, k2


def _check_8b(plot: str, runs: list[Run]) -> tuple[float, float, float]:
    ks = set()
    for r in runs:
        if r.names != ["x1", "x2", "x3"] or r.holonomic is None:
            raise UsageError(f"plot {plot}: {r.path}: expected a run of Example 8B "
                             f"(coordinates [x1, x2, x3], constraint on the paraboloid)")
        require_ok(r, plot)
        ks.add(_k_of(r))
    if len(ks) != 1:
        raise UsageError(f"plot {plot}: the runs have different (k1, k): {sorted(ks)}")
    k1, k = ks.pop()
    if k * k1 >= 0:
        raise UsageError(f"plot {plot}: k*k1 must be negative for the ring (k1 = {k1:g}, "
                         f"k = {k:g})")
    return k1, k, math.sqrt(-2 * k / k1)


def _ring_and_origin(plot: str, doc: dict, rho: float):
    circles = [s for s in doc["sets"] if s.get("kind") == "continuum"
               and (s.get("parameters") or []) == ["theta"]]
    origin = [s for s in isolated_points(doc)
              if all(abs(v) < 1e-9 for v in s["point"].values())]
    if doc.get("n") != 3 or len(circles) != 1 or len(origin) != 1:
        raise UsageError(f"plot {plot}: {doc['_path']}: expected the equilibria of Example 8B "
                         f"(one circle and the origin)")
    ring_at = set_parametrization(circles[0], plot)
    radius = float(np.hypot(ring_at(0.0)["x2"], ring_at(0.0)["x3"]))
    if abs(radius - rho) > 1e-6 * rho:
        raise UsageError(f"plot {plot}: {doc['_path']}: ring radius {radius:g} differs from the "
                         f"runs' rho = {rho:g} (run the equilibria with the runs' parameters)")
    return circles[0], ring_at, origin[0], radius


def _vstar(s, k1, k):
    return s ** 2 / 2 * (k + k1 * s ** 2 / 4)


def _energy_8b(run: Run, k1: float, k: float) -> np.ndarray:
    """The energy of the equation before Fig. 6 (= T + V of Eq. 134)."""
    q2, q3, v2, v3 = run.coord("x2"), run.coord("x3"), run.vel("x2"), run.vel("x3")
    r2 = q2 ** 2 + q3 ** 2
    return ((1 + q2 ** 2) * v2 ** 2 + (1 + q3 ** 2) * v3 ** 2 + 2 * q2 * q3 * v2 * v3) / 2 \
        + r2 * (k1 * r2 + 4 * k) / 8


def plane_coordinates(run: Run, rho: float, k1: float, k: float, plot: str = "") -> dict:
    """(x, x_dot, h) of a run in its plane theta = theta0 (Eqs. 144-145)."""
    q2, q3, v2, v3 = run.coord("x2"), run.coord("x3"), run.vel("x2"), run.vel("x3")
    if "theta0" in run.parameters:
        th = run.param("theta0")
    else:
        th = math.atan2(q3[0], q2[0])
    c, s_ = math.cos(th), math.sin(th)
    s = q2 * c + q3 * s_
    off = -q2 * s_ + q3 * c
    sd = v2 * c + v3 * s_
    scale = max(1.0, float(np.max(np.abs(s))))
    if float(np.max(np.abs(off))) > 1e-6 * scale:
        raise UsageError(f"plot {plot}: {run.path}: the orbit leaves the plane theta = "
                         f"{th:.6g} (by {np.max(np.abs(off)):.3g}); start it with theta_dot = 0")
    x = s - rho
    h = (1 + s ** 2) * sd ** 2 / 2 + _vstar(s, k1, k)
    return {"theta0": th, "s": s, "x": x, "x_dot": sd, "h": h, "off_plane": float(
        np.max(np.abs(off)))}


def _plane_portrait(plot: str, inputs, output, options, fig_no: int) -> str:
    defaults = {5: {"xlim": "-5.5,1.5", "ylim": "-2.5,2.5"},
                8: {"xlim": "-6,2", "ylim": "-4,4"}}[fig_no]
    opts = Options(plot, options, defaults)
    runs, (doc,) = split_inputs(plot, inputs, runs=(1, None), equilibria=(1, 1))
    k1, k, rho = _check_8b(plot, runs)
    if (fig_no == 5) != (k < 0):
        raise UsageError(f"plot {plot}: Fig. {fig_no} needs k {'< 0' if fig_no == 5 else '> 0'}"
                         f" (got k = {k:g}); use {'fig08' if fig_no == 5 else 'fig05'}")
    circle, _, origin, radius = _ring_and_origin(plot, doc, rho)
    levels = []
    if origin["verdict"] == "conditionally unstable":
        levels.append(0.0)
    if circle["verdict"] == "conditionally unstable":
        levels.append(float(_vstar(radius, k1, k)))
    h_star = levels[0] if levels else None

    xlim, ylim = opts.numbers("xlim", 2), opts.numbers("ylim", 2)
    fig = new_figure((8.5, 9))
    grid = fig.add_gridspec(2, 1, height_ratios=[1, 2.2], hspace=0.08)
    axv = fig.add_subplot(grid[0])
    ax = fig.add_subplot(grid[1], sharex=axv)
    xs = np.linspace(*xlim, 600)
    axv.plot(xs, _vstar(xs + rho, k1, k), color="k", lw=1.2)
    axv.axhline(0, color="grey", lw=0.5)
    if h_star is not None:
        axv.axhline(h_star, color="tab:red", lw=0.8, ls=":", label=f"critical level h* = "
                    f"{h_star:.4g}")
        axv.legend(loc="upper left", fontsize=8)
    axv.set_ylabel("V*(x), Eq. (145)")
    axv.grid(True, alpha=0.3)
    axv.tick_params(labelbottom=False)
    vals = _vstar(np.array([rho, 0.0, radius]), k1, k)
    axv.set_ylim(min(float(vals.min()), 0.0) - 2, max(float(np.abs(vals).max()), 2.0) * 1.6)
    classes: dict[str, int] = {}
    labelled = set()
    sep_runs = []
    palette = iter(PALETTE * 4)
    for r in runs:
        pc = plane_coordinates(r, rho, k1, k, plot)
        h0 = float(pc["h"][0])
        on_level = h_star is not None and abs(h0 - h_star) < H_TOL * max(1.0, abs(h_star))
        if on_level and fig_no == 5:
            kind, colour, lw = "homoclinic orbits (h = 0)", "tab:red", 1.8
        elif on_level and float(np.max(np.abs(pc["s"]))) <= radius * (1 + 1e-3):
            kind, colour, lw = f"heteroclinic orbits (h = {h_star:.4g})", "tab:red", 1.8
        elif on_level:
            entering = abs(pc["s"][-1]) < abs(pc["s"][0])
            kind = "orbits entering the ring points" if entering else \
                "orbits leaving the ring points"
            colour, lw = ("tab:green" if entering else "k"), 1.2
        elif h_star is not None and h0 > h_star:
            kind, colour, lw = (f"orbits outside (h > {h_star:.4g})", "k" if fig_no == 5 else
                                "tab:gray", 0.9)
        else:
            kind = f"periodic orbits (h < {h_star:.4g})" if h_star is not None else "orbits"
            colour, lw = ("tab:cyan" if fig_no == 8 else next(palette)), 1.1
        classes[kind] = classes.get(kind, 0) + 1
        if on_level:
            sep_runs.append((r, pc))
        ax.plot(pc["x"], pc["x_dot"], color=colour, lw=lw,
                label=None if kind in labelled else kind)
        labelled.add(kind)
    seen = {}
    for x, entry in ((-rho, origin), (radius - rho, circle), (-radius - rho, circle)):
        label, colour, ld = _eq_marker(ax, x, 0.0, entry)
        seen[("ring of equilibria: " if entry is circle else "origin: ") + label] = (colour, ld)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("x  (rho + x = signed distance from the x1 axis in the plane theta = "
                  "theta0)")
    ax.set_ylabel("x_dot")
    ax.grid(True, alpha=0.3)
    first = ax.legend(loc="upper left", fontsize=7.5, title="orbits (cdyn runs)",
                      title_fontsize=8)
    ax.add_artist(first)
    _verdict_legend(ax, seen, loc="lower left", fontsize=7.5,
                    title="equilibria in the plane (colour = cdyn verdict)", title_fontsize=8)
    what = "homoclinic" if fig_no == 5 else "heteroclinic"
    fig.suptitle(f"{PAPER}, Fig. {fig_no}: Example 8B, (x, x_dot) plane, {what} orbits; "
                 f"k = {k:g}, k1 = {k1:g}, rho = {rho:g}", fontsize=11, y=0.93)

    measured = {"k": k, "k1": k1, "rho": rho, "h_star": h_star, "orbit_classes": classes,
                "origin_verdict": origin["verdict"], "ring_verdict": circle["verdict"],
                "origin_x": -rho, "ring_x": [radius - rho, -radius - rho]}
    if sep_runs:
        dev = max(float(np.max(np.abs(pc["h"] - h_star))) for _, pc in sep_runs)
        measured["critical_orbits_max_abs_h_minus_hstar"] = dev
        right = [pc["x"][pc["s"] > 0] for _, pc in sep_runs if np.any(pc["s"] > 0)]
        left = [pc["x"][pc["s"] < 0] for _, pc in sep_runs if np.any(pc["s"] < 0)]
        if fig_no == 5:
            if right:
                measured["right_loop_x_range"] = [float(min(a.min() for a in right)),
                                                  float(max(a.max() for a in right))]
            if left:
                measured["left_loop_x_range"] = [float(min(a.min() for a in left)),
                                                 float(max(a.max() for a in left))]
            measured["predicted_right_loop"] = [-rho, (math.sqrt(2) - 1) * rho]
            measured["predicted_left_loop"] = [-(math.sqrt(2) + 1) * rho, -rho]
        else:
            het = [pc["x"] for _, pc in sep_runs
                   if float(np.max(np.abs(pc["s"]))) <= radius * (1 + 1e-3)]
            if het:
                measured["heteroclinic_x_range"] = [float(min(a.min() for a in het)),
                                                    float(max(a.max() for a in het))]
            measured["predicted_h_star"] = -k ** 2 / (2 * k1)
    if fig_no == 5 and "right_loop_x_range" in measured:
        lo, hi = measured["right_loop_x_range"]
        caption = (f"Fig. 5: homoclinic loops on h = 0 (|h| <= "
                   f"{measured['critical_orbits_max_abs_h_minus_hstar']:.2g}); right loop "
                   f"{lo:.4f} < x <= {hi:.6f} (paper: -rho < x <= (sqrt 2 - 1) rho = "
                   f"{(math.sqrt(2) - 1) * rho:.6f})")
    else:
        caption = (f"Fig. {fig_no}: {len(runs)} orbits in the (x, x_dot) plane; origin "
                   f"{origin['verdict']}, ring {circle['verdict']}; h* = "
                   f"{h_star if h_star is not None else float('nan'):.4g}")
    save_png(fig, output, plot, make_meta(
        plot, f"Fig. {fig_no}", caption, f"the potential V*(x) of Eq. (145) and the (x, x_dot) "
        f"phase portrait of Example 8B in a plane theta = const with the {what} orbits",
        CLAIM_FIG5 if fig_no == 5 else CLAIM_FIG8, measured,
        [r.describe() for r in runs] + [equilibria_source(doc, {"k1": k1, "k": k})]))
    return caption


def fig05(inputs, output, options) -> str:
    """Fig. 5: Example 8B (x, x_dot) portrait with the homoclinic loops (k < 0 < k1)."""
    return _plane_portrait("fig05", inputs, output, options, 5)


def fig08(inputs, output, options) -> str:
    """Fig. 8: Example 8B (x, x_dot) portrait with the heteroclinic orbits (k > 0 > k1)."""
    return _plane_portrait("fig08", inputs, output, options, 8)


def _plane_angle(run: Run) -> float:
    if "theta0" in run.parameters:
        return run.param("theta0")
    return math.atan2(run.coord("x3")[0], run.coord("x2")[0])


def _orbits3d(plot: str, inputs, output, options, fig_no: int) -> str:
    opts = Options(plot, options, {"views": "q2_dot,q3_dot", "box": "3"})
    runs, (doc,) = split_inputs(plot, inputs, runs=(1, None), equilibria=(1, 1))
    k1, k, rho = _check_8b(plot, runs)
    if (fig_no == 9) != (k > 0):
        raise UsageError(f"plot {plot}: Fig. {fig_no} needs k {'> 0' if fig_no == 9 else '< 0'}"
                         f" (got k = {k:g})")
    circle, ring_at, origin, radius = _ring_and_origin(plot, doc, rho)
    views = [v.strip() for v in opts.text("views").split(",") if v.strip()]
    if not views or any(v not in ("q2_dot", "q3_dot") for v in views):
        raise UsageError(f"plot {plot}: option views: a comma list of q2_dot, q3_dot")
    box = opts.number("box")
    h_star = 0.0 if k < 0 else float(_vstar(radius, k1, k))
    rows = []
    plane_colours: dict[float, str] = {}
    homoclinic_colours = iter(["magenta", "tab:red", "tab:blue", "darkorange", "olive"] * 4)
    periodic_colours = iter(["tab:green", "tab:cyan", "olive", "teal"] * 4)
    for r in runs:
        energy = _energy_8b(r, k1, k)
        h0 = float(energy[0])
        on_level = abs(h0 - h_star) < H_TOL * max(1.0, abs(h_star))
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
                kind, colour = f"heteroclinic (h = h* = {h_star:.4g})", "tab:red"
            elif h0 < h_star:
                kind, colour = f"periodic, {deg}", next(periodic_colours)
            else:
                kind, colour = f"open, {deg}", "tab:blue"
        elif on_level:
            if key not in plane_colours:
                plane_colours[key] = next(homoclinic_colours)
            colour = plane_colours[key]
            ls = "-" if s0 >= 0 else "--"
            kind = f"homoclinic (h = 0), theta0 = {math.degrees(theta) % 180:.0f} deg"
        elif fig_no == 7 and float(np.max(np.abs(ang_mom))) < 1e-12:
            kind, colour = "Fig. 6 orbit near the ring (eps2 = 0)", "0.55"
        else:
            kind, colour = "orbit near the ring", "tab:green"
            if fig_no == 7 and "eps2" in r.parameters:
                kind += f" (eps2 = {r.param('eps2'):g})"
        ang = np.unwrap(np.arctan2(q3, q2))
        rows.append({
            "run": r, "kind": kind, "colour": colour, "ls": ls, "h0": h0,
            "theta0": theta, "max_abs_h_drift": float(np.max(np.abs(energy - h0))),
            "angular_momentum": float(ang_mom[0]),
            "radius_range": [float(rad.min()), float(rad.max())],
            "x_range": [float(rad.min() - rho), float(rad.max() - rho)],
            "swept_angle_deg": float(np.degrees(ang[-1] - ang[0])),
            "start": [float(q2[0]), float(q3[0])], "t_end": float(r.t[-1])})

    near = [row for row in rows if "near the ring" in row["kind"]]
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
            if fig_no == 9 and row["kind"].startswith("heteroclinic"):
                a = math.atan2(row["start"][1], row["start"][0])
                for ang in (a, a + math.pi):
                    ax.scatter([radius * math.cos(ang)], [radius * math.sin(ang)], [0.0],
                               color=ring_colour, s=45, edgecolors="k", depthshade=False)
        origin_label, origin_ld = None, False
        if not zoom:
            origin_label, _, origin_ld = _eq_marker(ax, 0.0, 0.0, origin, size=50, zs=0.0)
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
                handles.append(Line2D([], [], ls="", marker="o", ms=7,
                                      color=verdict_colour(origin["verdict"]),
                                      markeredgecolor="tab:green" if origin_ld else "k",
                                      markeredgewidth=2.5 if origin_ld else 0.8))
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
                "orbits": [{key: v for key, v in row.items() if key not in ("run", "colour",
                                                                           "ls")}
                           for row in rows]}
    kinds: dict[str, int] = {}
    for row in rows:
        kinds[row["kind"]] = kinds.get(row["kind"], 0) + 1
    measured["orbit_classes"] = kinds
    spiral = [row for row in rows if row["kind"].startswith("orbit near the ring")]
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
