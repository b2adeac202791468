"""The bifurcation diagram of a `cdyn continue` document: `cdyn plot OUT.json|OUT.h5 -o F`.

``view=diagram`` (the default): one coordinate (``coordinate=NAME``, default the first)
against the parameter, each branch drawn piece by piece in its verdict's colour, stable
pieces solid and the others dashed (unstable) or dotted (inconclusive); special points
marked and labelled (LP fold, BP branch point, H Hopf, F flutter); the default for a
``--param2`` document is ``view=boundary``: its fold and Hopf curves in the parameter
plane (NAME across, NAME2 up). ``view=campbell``: the
frequencies |Im lam| of the oscillatory roots (Im lam > 0) against the parameter, one
marker per root and point, with the Hopf and flutter frequencies marked. ``title`` sets
the title.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cdyn.engine.analysis.verdicts import INCONCLUSIVE, STABLE_VERDICTS
from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import Options, make_meta, new_figure, verdict_colour
from cdyn.engine.figures.output import save_figure

PLOT = "continuation"
OPTIONS = {"view": "", "coordinate": "", "title": ""}
FORMAT = "cdyn.continuation"
#: Marker and label of each kind of special point.
SPECIAL_MARKS = {"fold": ("s", "LP"), "branch_point": ("D", "BP"), "hopf": ("o", "H"),
                 "flutter": ("^", "F")}


def is_continuation(path: Path) -> bool:
    """Whether ``path`` is a `cdyn continue` document (JSON or HDF5)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return False
        return isinstance(doc, dict) and "branches" in doc and "parameter" in doc
    from cdyn.engine.io.records import read_root_attrs

    return (read_root_attrs(path, ["format"]) or {}).get("format") == FORMAT


def load_document(path: Path) -> dict:
    """A continuation document from its .json or .h5 file."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"plot {PLOT}: input {path} does not exist")
    if path.suffix.lower() == ".json":
        doc = json.loads(path.read_text())
    else:
        from cdyn.engine.io.records import read_root_attrs

        attrs = read_root_attrs(path, ["format", "document"]) or {}
        if attrs.get("format") != FORMAT or "document" not in attrs:
            raise UsageError(f"plot {PLOT}: {path} is not a `cdyn continue -o` document")
        doc = json.loads(attrs["document"])
    if not isinstance(doc, dict) or not isinstance(doc.get("branches"), list):
        raise UsageError(f"plot {PLOT}: {path} is not a `cdyn continue` document")
    return doc


def _style(verdict: str) -> str:
    if verdict in STABLE_VERDICTS:
        return "-"
    return ":" if verdict == INCONCLUSIVE else "--"


def continuation_plot(inputs: list[Path], output: Path, options: dict[str, str]) -> str:
    """Bifurcation diagram (or Campbell diagram) of a `cdyn continue` document."""
    opts = Options(PLOT, options, OPTIONS)
    doc = load_document(inputs[0])
    view = opts.text("view") or ("boundary" if doc.get("curves") else "diagram")
    if view not in ("diagram", "campbell", "boundary"):
        raise UsageError(f"plot {PLOT}: option view: expected diagram, campbell or "
                         f"boundary, got '{view}'")
    if view == "boundary" and not doc.get("curves"):
        raise UsageError(f"plot {PLOT}: view=boundary needs a `cdyn continue --param2` "
                         "document (it has no curves)")
    names = list(doc.get("coordinates") or (doc["branches"][0]["points"][0]["q"]
                                            if doc["branches"] and
                                            doc["branches"][0]["points"] else []))
    coordinate = opts.text("coordinate") or (names[0] if names else "")
    if coordinate not in names:
        raise UsageError(f"plot {PLOT}: option coordinate: '{coordinate}' is not a "
                         f"coordinate (coordinates: {', '.join(names)})")
    name = doc["parameter"]
    fig = new_figure()
    ax = fig.add_subplot(1, 1, 1)
    seen: dict[str, object] = {}
    if view == "diagram":
        _diagram(ax, doc, coordinate, seen)
        ax.set_ylabel(coordinate)
    elif view == "boundary":
        for c in doc["curves"]:
            (line,) = ax.plot([x["p"] for x in c["points"]], [x["p2"] for x in c["points"]],
                              "-", lw=1.8, color="k" if c["kind"] == "fold" else "tab:red")
            seen.setdefault(f"{c['kind']} curve", line)
        ax.set_ylabel(doc["parameter2"])
    else:
        _campbell(ax, doc)
        ax.set_ylabel("frequency |Im λ| (rad/s)")
    ax.set_xlabel(name)
    what = {"diagram": "bifurcation diagram", "campbell": "Campbell diagram",
            "boundary": "fold and Hopf curves"}[view]
    title = opts.text("title") or f"{doc.get('spec', '')}: {what} in {name}".lstrip(": ")
    ax.set_title(title)
    if seen:
        ax.legend(list(seen.values()), list(seen), fontsize=8, loc="best")
    ax.grid(True, alpha=0.3)
    kinds = [s["kind"] for s in doc["special_points"]]
    caption = (f"{len(doc['branches'])} branch(es) in {name}; special points: "
               + (", ".join(f"{k} at {s['p']:.8g}" for k, s in
                            zip(kinds, doc["special_points"], strict=True)) or "none"))
    meta = make_meta(PLOT, title, caption, f"{view} of a continuation", "",
                     {"special_points": doc["special_points"], "view": view},
                     [str(inputs[0])])
    save_figure(fig, output, PLOT, meta)
    return caption


def _diagram(ax, doc: dict, coordinate: str, seen: dict) -> None:
    for branch in doc["branches"]:
        pts = branch["points"]
        p = np.array([x["p"] for x in pts])
        y = np.array([x["q"][coordinate] for x in pts])
        verdicts = [x["verdict"] for x in pts]
        start = 0
        for k in range(1, len(pts) + 1):
            if k == len(pts) or verdicts[k] != verdicts[start]:
                stop = min(k + 1, len(pts))  # joined to the next piece
                (line,) = ax.plot(p[start:stop], y[start:stop], _style(verdicts[start]),
                                  color=verdict_colour(verdicts[start]), lw=1.8)
                seen.setdefault(verdicts[start], line)
                start = k
    for s in doc["special_points"]:
        marker, label = SPECIAL_MARKS.get(s["kind"], ("x", s["kind"]))
        (h,) = ax.plot([s["p"]], [s["q"][coordinate]], marker, color="k", ms=7,
                       mfc="white", mew=1.5, zorder=5)
        ax.annotate(label, (s["p"], s["q"][coordinate]), textcoords="offset points",
                    xytext=(6, 6), fontsize=9)
        seen.setdefault(f"{label}: {s['kind'].replace('_', ' ')}", h)


def _campbell(ax, doc: dict) -> None:
    colours = ["tab:blue", "tab:purple", "tab:cyan", "tab:olive", "tab:brown", "tab:pink"]
    for k, branch in enumerate(doc["branches"]):
        ps, ws = [], []
        for x in branch["points"]:
            for _re, im in x["eigenvalues"]:
                if im > 0:
                    ps.append(x["p"])
                    ws.append(im)
        ax.plot(ps, ws, ".", ms=3, color=colours[k % len(colours)], label=f"branch {k}")
    for s in doc["special_points"]:
        if s.get("frequency") is not None:
            marker, label = SPECIAL_MARKS.get(s["kind"], ("x", s["kind"]))
            ax.plot([s["p"]], [s["frequency"]], marker, color="k", mfc="white", ms=8)
            ax.annotate(label, (s["p"], s["frequency"]), textcoords="offset points",
                        xytext=(6, 6), fontsize=9)
