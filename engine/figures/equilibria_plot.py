"""The equilibria of any spec in a chosen projection of q: `cdyn plot EQUILIBRIA.json -o F`.

Reads a `cdyn equilibria --json -o` document (.json) or its HDF5 form (.h5). Isolated
equilibria are markers (filled with the Main Result's verdict colour, a green rim where
Lagrange-Dirichlet proves what the Main Result leaves undecided, as in every figure);
one-parameter continua are curves, coloured piece by piece by the verdict of each region
of the parameter, with the region boundaries marked (black diamonds); two-parameter
continua are surfaces (a translucent sheet of sample points in 2-D, a surface in 3-D).
A continuum the document gives no parametrization of is listed as not drawn.

Options: ``x``, ``y`` (default: the first two coordinates), ``z`` (a third: 3-D axes),
``range=LO:HI`` (the span of every free parameter; default: around the isolated points
and the region boundaries), ``title``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cdyn.engine.errors import ExpressionError, UsageError
from cdyn.engine.figures._common import (
    VERDICT_LABELS,
    Options,
    equilibrium_marker,
    load_equilibria,
    make_meta,
    marker_handle,
    new_figure,
    verdict_colour,
)
from cdyn.engine.figures.output import save_figure

PLOT = "equilibria"
OPTIONS = {"x": "", "y": "", "z": "", "range": "", "title": ""}
#: Samples along a one-parameter set, and per side of a two-parameter one.
CURVE_SAMPLES, SURFACE_SAMPLES = 600, 40
#: Half-width of the default parameter span around the points of interest, and the span
#: when there are none.
SPAN_MARGIN, DEFAULT_SPAN = 1.0, (-3.0, 3.0)
#: Parameter values (within +-this) at which a set is tested for 2 pi-periodicity.
PERIOD_PROBE = 2.7
#: A projected set spanning less than this (relative to the axes) is seen end-on: a marker.
END_ON = 1e-9


def load_document(path: Path) -> dict:
    """An equilibria document from its .json or .h5 file."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        return load_equilibria(path, PLOT)
    from cdyn.engine.io.records import read_root_attrs

    attrs = read_root_attrs(path, ["format", "document"]) or {}
    if attrs.get("format") != "cdyn.equilibria" or "document" not in attrs:
        raise UsageError(f"plot {PLOT}: {path} is not a `cdyn equilibria -o` document")
    doc = json.loads(attrs["document"])
    doc["_path"] = str(path)
    return doc


def coordinate_names(doc: dict) -> list[str]:
    """The coordinates, in the document's order (from its points and parametrizations)."""
    for s in doc["sets"]:
        for key in ("point", "parametrization"):
            if isinstance(s.get(key), dict) and s[key]:
                return list(s[key])
    return []


def parametrize(entry: dict):
    """(parameter names, function of parameter arrays -> {coordinate: array}) of a
    continuum, parsed by cdyn's own expression parser; None without a parametrization."""
    import sympy as sp

    from cdyn.engine.spec.expressions import parse_expression

    par, params = entry.get("parametrization"), list(entry.get("parameters") or [])
    if not isinstance(par, dict) or not params:
        return None
    symbols = {p: sp.Symbol(p, real=True) for p in params}
    funcs = {}
    for coord, text in par.items():
        try:
            expr = parse_expression(text, symbols)
        except ExpressionError as exc:
            raise UsageError(f"plot {PLOT}: parametrization {coord} = {text}: {exc}") from None
        funcs[coord] = sp.lambdify(list(symbols.values()), expr, "numpy")

    def evaluate(*values):
        shape = np.broadcast(*values).shape
        with np.errstate(all="ignore"):
            return {c: np.broadcast_to(np.asarray(f(*values), dtype=float), shape)
                    for c, f in funcs.items()}

    return params, evaluate


def equilibria_plot(inputs: list[Path], output: Path, options: dict[str, str]) -> str:
    """The equilibrium sets of any spec in a projection of q, coloured by verdict."""
    opts = Options(PLOT, options, OPTIONS)
    if len(inputs) != 1:
        raise UsageError(f"plot {PLOT}: expected one equilibria document, got {len(inputs)}")
    doc = load_document(inputs[0])
    names = coordinate_names(doc)
    axes = [opts.text(k) for k in ("x", "y", "z")]
    axes = [a for a in axes[:2]] + ([axes[2]] if axes[2] else [])
    defaults = iter(n for n in names if n not in axes)
    axes = [a or next(defaults, "") for a in axes]
    if not all(axes) or len(names) < 2:
        raise UsageError(f"plot {PLOT}: a projection needs two coordinates (the document "
                         f"has {', '.join(names) or 'no sets'})")
    for a in axes:
        if a not in names:
            raise UsageError(f"plot {PLOT}: option x/y/z: no coordinate '{a}' (has: "
                             f"{', '.join(names)})")
    span = _span(doc, opts)
    three_d = len(axes) == 3
    fig = new_figure((9.5, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d" if three_d else None)
    legend: dict[str, tuple] = {}
    drawn = []
    for i, entry in enumerate(doc["sets"]):
        drawn.append(_draw_set(ax, i, entry, axes, span, legend))
    if any(d["boundaries"] for d in drawn):
        from matplotlib.lines import Line2D

        legend["region boundary (verdict changes)"] = Line2D(
            [], [], ls="", marker="D", ms=7, color="black", markerfacecolor="white")
    if not three_d:
        ax.grid(True, alpha=0.3)
    for setter, name in zip((ax.set_xlabel, ax.set_ylabel, getattr(ax, "set_zlabel", None)),
                            axes, strict=False):
        setter(name)
    if legend:
        # Outside the axes (the constrained layout makes room for it, also beside 3-D axes).
        fig.legend(list(legend.values()), list(legend), loc="outside right upper",
                   fontsize=8)
    title = opts.text("title") or (f"{doc.get('spec', '?')}: {len(doc['sets'])} equilibrium "
                                   f"set(s) in ({', '.join(axes)})")
    ax.set_title(title, fontsize=11)
    skipped = [d["index"] for d in drawn if d["drawn"] == "not drawn"]
    caption = (f"equilibria of {doc.get('spec', '?')} in ({', '.join(axes)}): "
               f"{sum(d['drawn'] == 'marker' for d in drawn)} markers, "
               f"{sum(d['drawn'] == 'curve' for d in drawn)} curves, "
               f"{sum(d['drawn'] == 'surface' for d in drawn)} surfaces"
               + (f"; sets {skipped} not drawn (no parametrization)" if skipped else ""))
    meta = make_meta(PLOT, title, caption, "equilibrium sets coloured by verdict", "",
                     {"sets": drawn, "axes": axes, "span": list(span)}, [doc["_path"]])
    save_figure(fig, output, PLOT, meta)
    return caption


def _span(doc: dict, opts: Options) -> tuple[float, float]:
    raw = opts.text("range")
    if raw:
        lo, hi = opts.numbers("range", 2, sep=":")
        if not hi > lo:
            raise UsageError(f"plot {PLOT}: option range: expected LO:HI with LO < HI, got "
                             f"'{raw}'")
        return lo, hi
    marks = [float(v) for s in doc["sets"] for v in (s.get("point") or {}).values()]
    marks += [float(r[k]) for s in doc["sets"] for r in s.get("regions") or []
              for k in ("from", "to") if r.get(k) is not None]
    marks = [m for m in marks if np.isfinite(m)]
    if not marks:
        return DEFAULT_SPAN
    return min(marks) - SPAN_MARGIN, max(marks) + SPAN_MARGIN


def _add(legend: dict, verdict: str, handle) -> None:
    legend.setdefault(VERDICT_LABELS.get(verdict, verdict), handle)


def _draw_set(ax, i: int, entry: dict, axes: list[str], span, legend: dict) -> dict:
    """Draw set ``i``; returns what was drawn (for the figure's metadata)."""
    info = {"index": i, "kind": entry.get("kind"), "dimension": entry.get("dimension"),
            "verdict": entry.get("verdict"), "drawn": "not drawn", "boundaries": []}
    point = entry.get("point")
    if isinstance(point, dict) and point:
        coords = [float(point[a]) for a in axes]
        label, colour, rimmed = equilibrium_marker(ax, coords[0], coords[1], entry,
                                                   zs=coords[2] if len(axes) == 3 else None)
        legend.setdefault(label, marker_handle(colour, rimmed))
        info["drawn"] = "marker"
        return info
    found = parametrize(entry)
    if found is None:
        return info
    params, evaluate = found
    if len(params) == 1:
        _draw_curve(ax, entry, params[0], evaluate, axes, span, legend, info)
    else:
        _draw_surface(ax, entry, params, evaluate, axes, span, legend, info)
    return info


def _draw_curve(ax, entry, param, evaluate, axes, span, legend, info) -> None:
    from matplotlib.lines import Line2D

    regions = entry.get("regions") or [{"from": None, "to": None,
                                        "verdict": entry["verdict"]}]
    lo, hi = _periodic_span(evaluate) or span
    pieces = []
    for reg in regions:
        a = lo if reg["from"] is None else max(lo, float(reg["from"]))
        b = hi if reg["to"] is None else min(hi, float(reg["to"]))
        if b > a:
            pieces.append((a, b, reg["verdict"]))
    for a, b, verdict in pieces:
        s = np.linspace(a, b, CURVE_SAMPLES)
        values = evaluate(s)
        xyz = [values[c] for c in axes]
        colour = verdict_colour(verdict)
        if max(float(np.nanmax(v) - np.nanmin(v)) for v in xyz) < END_ON:
            # The set runs along a coordinate outside the projection: seen end-on.
            ax.scatter(*[[v[0]] for v in xyz], s=90, marker="o", facecolors="none",
                       edgecolors=colour, linewidths=2.5, zorder=4)
        else:
            ax.plot(*xyz, "-", color=colour, lw=2.5, zorder=3)
        _add(legend, verdict, Line2D([], [], color=colour, lw=2.5))
    for reg in regions:
        for key in ("from", "to"):
            value = reg.get(key)
            if value is not None and lo <= float(value) <= hi and \
                    float(value) not in info["boundaries"]:
                info["boundaries"].append(float(value))
                at = evaluate(np.array([float(value)]))
                ax.scatter(*[at[c] for c in axes], marker="D", s=45, color="white",
                           edgecolors="black", linewidths=1.2, zorder=6)
    info["drawn"] = "curve"
    info["pieces"] = [[a, b, v] for a, b, v in pieces]
    info["parameter"] = param


def _periodic_span(evaluate) -> tuple[float, float] | None:
    """[-pi, pi] when the set is 2 pi-periodic in its parameter (a circle drawn by an
    angle: a span from the points of interest would draw an arc), else None."""
    s = np.linspace(-PERIOD_PROBE, PERIOD_PROBE, 7)
    here, shifted = evaluate(s), evaluate(s + 2 * np.pi)
    if all(np.allclose(here[c], shifted[c], rtol=1e-9, atol=1e-12) for c in here) and \
            any(np.ptp(here[c]) > 0 for c in here):
        return -np.pi, np.pi
    return None


def _draw_surface(ax, entry, params, evaluate, axes, span, legend, info) -> None:
    from matplotlib.patches import Patch

    s = np.linspace(*span, SURFACE_SAMPLES)
    grids = np.meshgrid(*[s] * len(params), indexing="ij")
    values = evaluate(*grids)
    colour = verdict_colour(entry["verdict"])
    xyz = [values[c] for c in axes]
    if len(axes) == 3 and len(params) == 2:
        ax.plot_surface(*xyz, color=colour, alpha=0.35, linewidth=0)
    else:
        ax.scatter(*[v.ravel() for v in xyz], s=4, color=colour, alpha=0.25, linewidths=0,
                   zorder=1)
    _add(legend, entry["verdict"] + " (surface)", Patch(color=colour, alpha=0.35))
    info["drawn"] = "surface"
    info["parameters"] = params
