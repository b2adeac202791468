"""``cdyn modes``: the modes of every equilibrium of a spec, as a document, a table and a
file (JSON or HDF5).

For every isolated equilibrium the modes at the point; for a continuum the modes at one
sample point of it (the note says which), or, with ``at``, at the given point (which must
be an equilibrium). The document is

    {"spec": ..., "coordinates": [...], "equilibria": [{"q": {...}, "set": k,
     "set_kind": ..., "eigenvalues": [[re, im], ...], "modes": [{"eigenvalue": [re, im],
     "frequency": ..., "damped_frequency": ..., "damping_ratio": ..., "shape": {...},
     ...}], "zero_roots": {"count": ..., "directions": [...]}}], "notes": [...]}

(:mod:`~cdyn.engine.analysis.modes` defines each field).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import sympy as sp

from cdyn.engine.analysis.equilibria import _on_set, find_equilibria
from cdyn.engine.analysis.modes import ModeAnalysis, set_tangent
from cdyn.engine.analysis.stability import StabilityAnalysis, _sample
from cdyn.engine.errors import Problem, SpecError, UsageError
from cdyn.engine.io.hdf5 import (
    set_attrs,
    write_dataset,
    write_document,
    write_string_dataset,
)
from cdyn.engine.model.system import ConstrainedSystem

FORMAT = "cdyn.modes"
FORMAT_VERSION = 1
#: ``--at``: a point whose equilibrium residual (max |q_ddot(q, 0)|, |phi|) exceeds this,
#: relative to 1 + the largest coordinate, is not an equilibrium.
AT_RESIDUAL_TOL = 1e-8


def parse_at(text: str | None, names: tuple[str, ...]) -> dict[str, float] | None:
    """``--at x1=0.5,x2=0`` as a point (every coordinate must be given)."""
    if text is None:
        return None
    point: dict[str, float] = {}
    for item in (p for p in text.split(",") if p.strip()):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in names:
            raise UsageError(f"--at: expected NAME=VALUE for the coordinates "
                             f"{', '.join(names)}, got '{item.strip()}'")
        try:
            point[name] = float(value)
        except ValueError:
            raise UsageError(f"--at: {name}: not a number: '{value.strip()}'") from None
        if not np.isfinite(point[name]):
            raise UsageError(f"--at: {name}: must be finite, got {value.strip()}")
    missing = [n for n in names if n not in point]
    if missing:
        raise UsageError(f"--at: give every coordinate; missing {', '.join(missing)}")
    return point


def modes_document(spec, at: str | None = None) -> dict:
    """The modes document of ``spec`` (see the module docstring).

    Raises
    ------
    SpecError
        A time-dependent system.
    UsageError
        A bad ``at``, or one that is not an equilibrium.
    """
    system = ConstrainedSystem(spec)
    if not system.is_autonomous:
        raise SpecError(spec.source, [Problem(
            "spec", "the system depends on t explicitly; modes need an autonomous system "
            "(M, Q, phi and psi free of t)", None)])
    names = tuple(str(q) for q in system.q)
    point = parse_at(at, names)
    problem, sets, notes = find_equilibria(system)
    analysis = ModeAnalysis(StabilityAnalysis(problem))
    notes = list(notes)
    entries = []
    if point is not None:
        _check_equilibrium(problem, point)
        by_symbol = {q: point[str(q)] for q in system.q}
        index = next((i for i, s in enumerate(sets) if _on_set(s, by_symbol)), None)
        tangent = None
        if index is not None and sets[index].parameters:
            values = _parameter_values(sets[index], point)
            tangent = set_tangent(sets[index], values, system.q) if values else None
        found = analysis.at(point, tangent)
        found.set_index, found.set_kind = index, (sets[index].kind if index is not None
                                                  else "given point")
        entries.append(found.entry(names))
    else:
        for i, s in enumerate(sets):
            if s.kind == "isolated":
                found = analysis.at(s.point())
            else:
                values = {p: sp.Float(_sample(*s.ranges.get(p, (None, None))), 30)
                          for p in s.parameters}
                where = {str(q): float(sp.N(s.parametrization.get(q, q).xreplace(values), 30))
                         for q in system.q}
                found = analysis.at(where, set_tangent(s, values, system.q))
                notes.append(f"set {i} is a {s.dimension}-dimensional continuum: its modes "
                             f"at the sample point {_text(where)} (--at chooses another)")
            found.set_index, found.set_kind = i, s.kind
            entries.append(found.entry(names))
    doc = {"spec": spec.name, "coordinates": list(names), "equilibria": entries,
           "notes": notes}
    if spec.units:
        doc["units"] = dict(spec.units)
    return doc


def _parameter_values(s, point: dict[str, float]) -> dict | None:
    """The set's parameter values at ``point`` (a parameter that is a coordinate reads
    it; an angle or other parameter: None)."""
    values = {}
    for p in s.parameters:
        if str(p) not in point:
            return None
        values[p] = sp.Float(point[str(p)], 30)
    return values


def _check_equilibrium(problem, point: dict[str, float]) -> None:
    values = {q: sp.Float(point[str(q)], 30) for q in problem.q}
    residual = [abs(complex(sp.N(e.xreplace(values), 30))) for e in problem.equations]
    scale = 1.0 + max(abs(v) for v in point.values())
    worst = max(residual, default=0.0)
    if not worst <= AT_RESIDUAL_TOL * scale:
        raise UsageError(f"--at: {_text(point)} is not an equilibrium (largest residual of "
                         f"the equilibrium equations {worst:.3g})")


def _text(point: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:.6g}" for k, v in point.items())


def format_table(doc: dict) -> str:
    """The text `cdyn modes` prints."""
    lines = [f"{doc['spec']}: {len(doc['equilibria'])} equilibrium point(s)"]
    for e in doc["equilibria"]:
        lines.append(f"  set {e['set'] if e['set'] is not None else '-'} ({e['set_kind']}) "
                     f"at {_text(e['q'])}")
        lines.append(f"    {'#':>2}  {'eigenvalue':<28} {'frequency':>12} {'damped':>12} "
                     f"{'zeta':>9}  shape")
        for k, m in enumerate(e["modes"]):
            re, im = m["eigenvalue"]
            value = f"{re:.6g}" if im == 0 else f"{re:.6g} ± {im:.6g}i"
            if m["multiplicity"] > 1:
                value += f" (x{m['multiplicity']})"
            zeta = "-" if m["damping_ratio"] is None else f"{m['damping_ratio']:.4g}"
            shape = ", ".join(f"{n}={v:.4g}" for n, v in m["shape"].items())
            lines.append(f"    {k:>2}  {value:<28} {m['frequency']:>12.6g} "
                         f"{m['damped_frequency']:>12.6g} {zeta:>9}  {shape}")
        zeros = e["zero_roots"]
        if zeros["count"]:
            kinds = [d["kind"] for d in zeros["directions"]]
            told = ", ".join(f"{kinds.count(k)} {k}" for k in dict.fromkeys(kinds))
            lines.append(f"    zero roots: {zeros['count']}" + (f" (directions: {told})"
                                                                 if told else ""))
    for note in doc["notes"]:
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def write(doc: dict, path: Path, spec) -> None:
    """Write the document: JSON (.json) or HDF5 (.h5, .hdf5: per equilibrium a group
    ``equilibria/K`` with datasets ``q`` (n,), ``eigenvalues`` (2n, 2), ``eigenvalue``
    (modes, 2), ``frequency``, ``damped_frequency``, ``damping_ratio`` (modes,; NaN for a
    real root), ``shape`` (modes, n), ``phase`` and ``shape_imag`` (modes, n; 0 for real
    modes), and the whole document as the root attribute ``document``)."""
    names = doc["coordinates"]

    def fill(f):
        set_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION,
                      "spec_name": spec.name, "spec_text": spec.text,
                      "spec_source": spec.source,
                      "parameters": json.dumps({k: float(v) for k, v in
                                                spec.parameter_values.items()},
                                               sort_keys=True),
                      "document": json.dumps(doc), "notes": "; ".join(doc["notes"])})
        write_string_dataset(f, "coordinates", names)
        for k, e in enumerate(doc["equilibria"]):
            base = f"equilibria/{k}"
            modes = e["modes"]
            write_dataset(f, f"{base}/q", np.array([e["q"][n] for n in names]))
            write_dataset(f, f"{base}/eigenvalues", np.array(e["eigenvalues"],
                                                             dtype=float).reshape(-1, 2))
            write_dataset(f, f"{base}/eigenvalue", np.array(
                [m["eigenvalue"] for m in modes], dtype=float).reshape(-1, 2))
            for key in ("frequency", "damped_frequency"):
                write_dataset(f, f"{base}/{key}", np.array([m[key] for m in modes],
                                                           dtype=float))
            write_dataset(f, f"{base}/damping_ratio", np.array(
                [np.nan if m["damping_ratio"] is None else m["damping_ratio"]
                 for m in modes], dtype=float))
            write_dataset(f, f"{base}/shape", np.array(
                [[m["shape"][n] for n in names] for m in modes], dtype=float
            ).reshape(-1, len(names)))
            write_dataset(f, f"{base}/phase", np.array(
                [[m.get("phase", {}).get(n, 0.0) for n in names] for m in modes],
                dtype=float).reshape(-1, len(names)))
            write_dataset(f, f"{base}/shape_imag", np.array(
                [[m.get("shape_imag", {}).get(n, 0.0) for n in names] for m in modes],
                dtype=float).reshape(-1, len(names)))

    write_document(path, doc, fill)
