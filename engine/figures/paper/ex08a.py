"""Figure 4: Example 8A, the particle on the parabola x1 = x2**2/2 (2-DOF).

Fig. 4 is the (x2, x2_dot) phase portrait from several runs. Orbits are coloured by their
energy level against the level of the unstable equilibria (the separatrices); the
equilibria are coloured by the verdicts of `cdyn equilibria`, with a green rim where the
Main Result is undecided but the Lagrange-Dirichlet test proves stability.
"""

from __future__ import annotations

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
    split_inputs,
    verdict_legend,
)

CLAIM_FIG4 = ("Fig. 4: the constrained system (126) has the origin and, for k1 k2 < 0, two more "
              "equilibria x2 = +-sqrt(-2 k2/k1). (a) k1 = -1, k2 = 1: the origin is stable "
              "(although the unconstrained system is unstable) and the two others unstable; "
              "(b) k1 = 1, k2 = -1: the origin is unstable and the two others stable. Stable "
              "equilibria green, unstable red.")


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
                       for e in points if e["verdict"] == UNSTABLE]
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
        if e_sep is not None and abs(level - e_sep) < CRITICAL_LEVEL_TOL * max(1.0, abs(e_sep)):
            kind, colour, lw = "separatrix", "tab:red", 1.8
        elif e_sep is not None and level > e_sep:
            kind, colour, lw = "outside", "k", 0.9
        else:
            kind, colour, lw = "inside", ORBIT_PALETTE[classes["inside"] % len(ORBIT_PALETTE)], 1.1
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
        label, colour, ld = equilibrium_marker(ax, e["point"]["x2"], 0.0, e)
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
    verdict_legend(ax, seen, loc="lower right", fontsize=8,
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

