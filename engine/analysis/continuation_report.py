"""``cdyn continue``: the continuation document as a table and a file (JSON or HDF5).

The document is made by :mod:`.continuation`; HDF5 holds it as the root attribute
``document`` (format ``cdyn.continuation``) and, per branch, the datasets
``branches/K/p`` (N,), ``branches/K/q`` (N, n), ``branches/K/eigenvalues`` (N, 2n, 2) and
``branches/K/verdict`` (N,) strings, and ``special_points/p`` (S,), ``special_points/q``
(S, n), ``special_points/kind`` (S,) strings and ``special_points/frequency`` (S,; NaN for
a fold or a branch point); with ``--param2``, ``curves/K/p`` and ``curves/K/p2`` (M,) and
the attribute ``kind`` of each fold or Hopf curve.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cdyn.engine.io.hdf5 import (
    set_attrs,
    write_dataset,
    write_document,
    write_string_dataset,
)

FORMAT = "cdyn.continuation"
FORMAT_VERSION = 1


def format_table(doc: dict) -> str:
    """The text ``cdyn continue`` prints: each branch's span and verdicts, the special
    points, the notes."""
    name = doc["parameter"]
    lines = [f"{doc.get('spec', '')}: {len(doc['branches'])} branch(es) in {name}".lstrip(": ")]
    for k, b in enumerate(doc["branches"]):
        pts = b["points"]
        if not pts:
            continue
        first, last = pts[0], pts[-1]
        lines.append(f"  branch {k}: {len(pts)} points, {name} {first['p']:.6g} -> "
                     f"{last['p']:.6g}, from {_q(first['q'])} to {_q(last['q'])}")
        runs = []
        for p in pts:
            if not runs or runs[-1][0] != p["verdict"]:
                runs.append([p["verdict"], p["p"], p["p"]])
            runs[-1][2] = p["p"]
        for verdict, a, c in runs:
            lines.append(f"    {verdict:<36} {name} {a:.10g} .. {c:.10g}")
    if doc["special_points"]:
        lines.append("  special points:")
    for s in doc["special_points"]:
        freq = "" if s["frequency"] is None else f", frequency {s['frequency']:.10g} rad/s"
        lines.append(f"    {s['kind']:<13} {name} = {s['p']:.12g} at {_q(s['q'])}{freq}")
    for c in doc.get("curves", []):
        pts = c["points"]
        if pts:
            lines.append(f"  {c['kind']} curve in ({name}, {doc['parameter2']}): "
                         f"{len(pts)} points, from ({pts[0]['p']:.10g}, {pts[0]['p2']:.6g}) "
                         f"to ({pts[-1]['p']:.10g}, {pts[-1]['p2']:.6g})")
    for note in doc.get("notes", []):
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def _q(q: dict) -> str:
    return ", ".join(f"{k}={v:.6g}" for k, v in q.items())


def write(doc: dict, path: Path, spec) -> None:
    """Write the document: JSON (.json) or HDF5 (.h5, .hdf5; see the module docstring)."""
    names = doc["coordinates"]

    def fill(f):
        set_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION,
                      "spec_name": spec.name, "spec_text": spec.text,
                      "spec_source": spec.source, "parameter": doc["parameter"],
                      "document": json.dumps(doc), "notes": "; ".join(doc.get("notes", []))})
        write_string_dataset(f, "coordinates", names)
        for k, b in enumerate(doc["branches"]):
            pts = b["points"]
            base = f"branches/{k}"
            write_dataset(f, f"{base}/p", np.array([p["p"] for p in pts], dtype=float))
            write_dataset(f, f"{base}/q", np.array([[p["q"][n] for n in names] for p in pts],
                                                   dtype=float).reshape(-1, len(names)))
            write_dataset(f, f"{base}/eigenvalues", np.array(
                [p["eigenvalues"] for p in pts], dtype=float).reshape(len(pts), -1, 2))
            write_string_dataset(f, f"{base}/verdict", [p["verdict"] for p in pts])
        specials = doc["special_points"]
        write_dataset(f, "special_points/p", np.array([s["p"] for s in specials], dtype=float))
        write_dataset(f, "special_points/q", np.array(
            [[s["q"][n] for n in names] for s in specials], dtype=float).reshape(-1, len(names)))
        write_string_dataset(f, "special_points/kind", [s["kind"] for s in specials])
        write_dataset(f, "special_points/frequency", np.array(
            [np.nan if s["frequency"] is None else s["frequency"] for s in specials],
            dtype=float))
        for k, c in enumerate(doc.get("curves", [])):
            write_dataset(f, f"curves/{k}/p", np.array([x["p"] for x in c["points"]]))
            write_dataset(f, f"curves/{k}/p2", np.array([x["p2"] for x in c["points"]]))
            set_attrs(f[f"curves/{k}"], {"kind": c["kind"]})

    write_document(path, doc, fill)
