"""Figure 3: Example 4A, the twisted surface Sigma accessible from a point (Eq. 76).

Orbits of the free particle under x_dot*z = y_dot through (a, b, c) satisfy
(x - a)(sqrt(1 + z**2) - sqrt(1 + c**2)) - (y - b)(asinh z - asinh c) = 0 (Eq. 76), so at
every height z the surface Sigma is a straight line through (a, b) in the (x, y) plane with
direction (asinh z - asinh c, sqrt(1 + z**2) - sqrt(1 + c**2)): a ruled, twisted surface.
The orbits drawn are cdyn runs of ex04a; the surface is Eq. (76) itself.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import (
    PAPER,
    Options,
    make_meta,
    new_figure,
    require_ok,
    save_png,
    split_inputs,
)

CLAIM = ("Fig. 3: the orbits through the origin lie in the two-dimensional twisted surface "
         "Sigma of Eq. (76) (blue z < 0, cyan z > 0; red: two representative orbits; black: the "
         "trivial straight-line orbits p = 0 and r = 0); no orbit from the origin reaches "
         "S2 = (-4, -5, -6), which is not on Sigma.")


def sigma_residual(x, y, z, a, b, c):
    """Left-hand side of Eq. (76) for r != 0 (zero on Sigma)."""
    return ((x - a) * (np.sqrt(1 + z ** 2) - np.sqrt(1 + c ** 2))
            - (y - b) * (np.arcsinh(z) - np.arcsinh(c)))


def sigma_direction(z, c):
    """Unit direction of Sigma's ruling line at height z (sign chosen with x >= 0)."""
    z = np.asarray(z, dtype=float)
    dx = np.arcsinh(z) - np.arcsinh(c)
    dy = np.sqrt(1 + z ** 2) - np.sqrt(1 + c ** 2)
    near = np.abs(z - c) < 1e-9
    dx = np.where(near, 1.0, dx)
    dy = np.where(near, c, dy)
    sign = np.where(dx < 0, -1.0, 1.0)
    norm = np.hypot(dx, dy)
    return sign * dx / norm, sign * dy / norm


def sigma_distance(point, a, b, c) -> float:
    """Distance, at the point's own height, from the point to Sigma's ruling line."""
    px, py, pz = point
    ux, uy = sigma_direction(pz, c)
    return float(abs((px - a) * uy - (py - b) * ux))


def fig03(inputs, output, options) -> str:
    """Fig. 3: the twisted surface Sigma of Example 4A (Eq. 76) with orbits through a point."""
    plot = "fig03"
    opts = Options(plot, options, {"through": "0,0,0", "point": "-4,-5,-6", "u": "5",
                                   "z": "6.5"})
    a, b, c = opts.numbers("through", 3)
    s2 = opts.numbers("point", 3)
    umax, zmax = opts.number("u"), opts.number("z")
    runs, _ = split_inputs(plot, inputs, runs=(1, None), equilibria=(0, 0))
    orbits = []
    for run in runs:
        if run.names != ["x", "y", "z"] or run.nonholonomic is None:
            raise UsageError(f"plot {plot}: {run.path}: expected a run of Example 4A "
                             f"(coordinates [x, y, z], constraint x_dot*z - y_dot)")
        require_ok(run, plot)
        x, y, z = run.coord("x"), run.coord("y"), run.coord("z")
        dist = np.sqrt((x - a) ** 2 + (y - b) ** 2 + (z - c) ** 2)
        if dist.min() > 1e-6 * max(1.0, abs(a) + abs(b) + abs(c)):
            raise UsageError(f"plot {plot}: {run.path}: the orbit does not pass through "
                             f"({a:g}, {b:g}, {c:g}) (closest {dist.min():.3g})")
        p, r = float(run.vel("x")[0]), float(run.vel("z")[0])
        trivial = abs(p) < 1e-12 or abs(r) < 1e-12
        resid = np.abs(sigma_residual(x, y, z, a, b, c))
        # distance from the ruling line at each height (Eq. 76 as a distance)
        ux, uy = sigma_direction(z, c)
        off = np.abs((x - a) * uy - (y - b) * ux)
        to_s2 = float(np.min(np.sqrt((x - s2[0]) ** 2 + (y - s2[1]) ** 2 + (z - s2[2]) ** 2)))
        orbits.append({"run": run, "x": x, "y": y, "z": z, "p": p, "r": r, "trivial": trivial,
                       "max_eq76": float(resid.max()), "max_off_sigma": float(off.max()),
                       "closest_to_point": to_s2})

    zz = np.linspace(-zmax, zmax, 121)
    uu = np.linspace(-umax, umax, 41)
    Z, U = np.meshgrid(zz, uu)
    ux, uy = sigma_direction(Z, c)
    X, Y = a + U * ux, b + U * uy
    fig = new_figure((13, 6.2))
    views = ((22, -58), (18, 35))
    s2_off = sigma_distance(s2, a, b, c)
    for k, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for mask, colour in ((Z <= 0, "tab:blue"), (Z >= 0, "cyan")):
            cols = np.where(mask.all(axis=0))[0]
            ax.plot_surface(X[:, cols], Y[:, cols], Z[:, cols], color=colour, alpha=0.35,
                            linewidth=0, antialiased=True, shade=True)
        for o in orbits:
            colour = "k" if o["trivial"] else "tab:red"
            label = (f"trivial orbit p = {o['p']:g}, r = {o['r']:g}" if o["trivial"]
                     else f"orbit p = {o['p']:g}, r = {o['r']:g}")
            ax.plot(o["x"], o["y"], o["z"], color=colour, lw=2 if not o["trivial"] else 1.4,
                    label=label)
        ax.scatter([a], [b], [c], marker="x", s=80, color="k", depthshade=False,
                   label=f"S1 = ({a:g}, {b:g}, {c:g})")
        ax.scatter([s2[0]], [s2[1]], [s2[2]], marker="o", s=40, color="k", depthshade=False,
                   label=f"S2 = ({s2[0]:g}, {s2[1]:g}, {s2[2]:g}), not on Sigma")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        lim = max(umax, abs(s2[0]), abs(s2[1])) + 0.5
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-max(zmax, abs(s2[2]) + 0.5), max(zmax, abs(s2[2]) + 0.5))
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(f"view {'ab'[k]}", fontsize=10)
        if k == 0:
            from matplotlib.patches import Patch

            handles, labels = ax.get_legend_handles_labels()
            handles += [Patch(color="tab:blue", alpha=0.5), Patch(color="cyan", alpha=0.5)]
            labels += ["Sigma, z < 0", "Sigma, z > 0"]
            ax.legend(handles, labels, loc="upper left", fontsize=7)
    fig.suptitle(f"{PAPER}, Fig. 3: Example 4A, the twisted surface Sigma (Eq. 76) through "
                 f"({a:g}, {b:g}, {c:g}) and orbits of cdyn runs", fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.9, wspace=0.05)
    moving = [o for o in orbits if not o["trivial"]]
    measured = {
        "orbits": len(orbits), "representative_orbits": len(moving),
        "trivial_orbits": len(orbits) - len(moving),
        "max_eq76_residual_on_orbits": max(o["max_eq76"] for o in orbits),
        "max_distance_orbits_to_sigma": max(o["max_off_sigma"] for o in orbits),
        "point": s2, "point_eq76_residual": float(sigma_residual(*s2, a, b, c)),
        "point_distance_to_sigma": s2_off,
        "closest_orbit_approach_to_point": min(o["closest_to_point"] for o in orbits),
    }
    caption = (f"Sigma through ({a:g}, {b:g}, {c:g}) with {len(moving)} orbits and "
               f"{len(orbits) - len(moving)} trivial orbits; orbits stay on Sigma within "
               f"{measured['max_distance_orbits_to_sigma']:.2g}; S2 is {s2_off:.3g} off Sigma")
    save_png(fig, output, plot, make_meta(
        plot, "Fig. 3", caption, "two views of the surface Sigma of Eq. (76) with orbits of "
        "Example 4A through the origin and the point S2", CLAIM, measured,
        [o["run"].describe() for o in orbits]))
    return caption
