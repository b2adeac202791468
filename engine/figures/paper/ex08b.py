"""Figures 5 and 8: Example 8B, the paraboloid with a ring of equilibria (3-DOF), in the
(x, x_dot) plane; also the 8B geometry shared with the 3-D views of :mod:`.ex08b_views`.

Figs. 5 and 8 are the (x, x_dot) portraits of 8B in a plane theta = theta0 through the x1
axis (Eq. 144): runs start in that plane with theta_dot = 0 and, since the angular momentum
(138) is conserved (k2 = k3), stay in it. There rho + x is the signed distance from the
axis, s = q2 cos(theta0) + q3 sin(theta0) (|s| = sqrt(q2**2 + q3**2); s < 0 is the
half-plane theta0 + pi), so the origin is at x = -rho and the ring cuts the plane at x = 0
and x = -2 rho. Orbits are coloured by their energy level h (Eq. 145) against the critical
level of the unstable equilibria; the equilibria are coloured by the verdicts of
`cdyn equilibria`.
"""

from __future__ import annotations

import math

import numpy as np

from cdyn.engine.analysis.verdicts import UNSTABLE
from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import (
    CRITICAL_LEVEL_TOL,
    ORBIT_PALETTE,
    PAPER,
    Options,
    Run,
    equilibria_source,
    equilibrium_marker,
    isolated_points,
    make_meta,
    new_figure,
    require_ok,
    save_png,
    set_parametrization,
    split_inputs,
    verdict_legend,
)

CLAIM_FIG5 = ("Fig. 5 (k = -4, k1 = 2, rho = 2): in the (x, x_dot) plane the unstable origin is at "
              "(-2, 0) (red) and the stable ring cuts the plane at (-4, 0) and (0, 0) (green); "
              "two homoclinic loops on the level h = 0 of Eq. (145), the right one over "
              "-rho < x <= (sqrt(2) - 1) rho, the left one over -(sqrt(2) + 1) rho < x <= -rho; "
              "periodic orbits inside (h < 0), open orbits outside (h > 0).")
CLAIM_FIG8 = ("Fig. 8 (k = 4, k1 = -2, rho = 2): the stable origin at (-2, 0) (green), the "
              "unstable ring at (-4, 0) and (0, 0) (red); two heteroclinic orbits (red) join "
              "them on the level h* = -k**2/(2 k1) = 4 and enclose periodic orbits (cyan); "
              "orbits entering the ring points green, leaving black.")


def _k_of(run: Run) -> tuple[float, float]:
    """(k1, k) of an 8B run (spec parameter k, or k2 = k3)."""
    k1 = run.param("k1")
    if "k" in run.parameters:
        return k1, run.param("k")
    k2, k3 = run.param("k2"), run.param("k3")
    if abs(k2 - k3) > 1e-12 * max(1.0, abs(k2)):
        raise UsageError(f"{run.path}: Example 8B figures need k2 = k3 (got {k2:g}, {k3:g})")
    return k1, k2


def check_8b(plot: str, runs: list[Run]) -> tuple[float, float, float]:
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


def ring_and_origin(plot: str, doc: dict, rho: float):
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


def vstar(s, k1, k):
    return s ** 2 / 2 * (k + k1 * s ** 2 / 4)


def energy_8b(run: Run, k1: float, k: float) -> np.ndarray:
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
    h = (1 + s ** 2) * sd ** 2 / 2 + vstar(s, k1, k)
    return {"theta0": th, "s": s, "x": x, "x_dot": sd, "h": h, "off_plane": float(
        np.max(np.abs(off)))}


def _plane_portrait(plot: str, inputs, output, options, fig_no: int) -> str:
    defaults = {5: {"xlim": "-5.5,1.5", "ylim": "-2.5,2.5"},
                8: {"xlim": "-6,2", "ylim": "-4,4"}}[fig_no]
    opts = Options(plot, options, defaults)
    runs, (doc,) = split_inputs(plot, inputs, runs=(1, None), equilibria=(1, 1))
    k1, k, rho = check_8b(plot, runs)
    if (fig_no == 5) != (k < 0):
        raise UsageError(f"plot {plot}: Fig. {fig_no} needs k {'< 0' if fig_no == 5 else '> 0'}"
                         f" (got k = {k:g}); use {'fig08' if fig_no == 5 else 'fig05'}")
    circle, _, origin, radius = ring_and_origin(plot, doc, rho)
    levels = []
    if origin["verdict"] == UNSTABLE:
        levels.append(0.0)
    if circle["verdict"] == UNSTABLE:
        levels.append(float(vstar(radius, k1, k)))
    h_star = levels[0] if levels else None

    xlim, ylim = opts.numbers("xlim", 2), opts.numbers("ylim", 2)
    fig = new_figure((8.5, 9))
    grid = fig.add_gridspec(2, 1, height_ratios=[1, 2.2], hspace=0.08)
    axv = fig.add_subplot(grid[0])
    ax = fig.add_subplot(grid[1], sharex=axv)
    xs = np.linspace(*xlim, 600)
    axv.plot(xs, vstar(xs + rho, k1, k), color="k", lw=1.2)
    axv.axhline(0, color="grey", lw=0.5)
    if h_star is not None:
        axv.axhline(h_star, color="tab:red", lw=0.8, ls=":", label=f"critical level h* = "
                    f"{h_star:.4g}")
        axv.legend(loc="upper left", fontsize=8)
    axv.set_ylabel("V*(x), Eq. (145)")
    axv.grid(True, alpha=0.3)
    axv.tick_params(labelbottom=False)
    vals = vstar(np.array([rho, 0.0, radius]), k1, k)
    axv.set_ylim(min(float(vals.min()), 0.0) - 2, max(float(np.abs(vals).max()), 2.0) * 1.6)
    classes: dict[str, int] = {}
    labelled = set()
    sep_runs = []
    palette = iter(ORBIT_PALETTE * 4)
    for r in runs:
        pc = plane_coordinates(r, rho, k1, k, plot)
        h0 = float(pc["h"][0])
        on_level = h_star is not None and abs(h0 - h_star) < CRITICAL_LEVEL_TOL * max(
            1.0, abs(h_star))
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
        label, colour, ld = equilibrium_marker(ax, x, 0.0, entry)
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
    verdict_legend(ax, seen, loc="lower left", fontsize=7.5,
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
