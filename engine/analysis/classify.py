"""`cdyn equilibria`: find the equilibrium sets and classify them; the JSON document."""

from __future__ import annotations

import json
from pathlib import Path

import sympy as sp

from cdyn.engine.analysis.equilibria import find_equilibria
from cdyn.engine.analysis.stability import StabilityAnalysis, lagrange_dirichlet
from cdyn.engine.errors import Problem, SpecError, UsageError
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import Spec

FORMAT = "cdyn.equilibria"
FORMAT_VERSION = 1


def analyze(spec: Spec) -> dict:
    """The equilibria document (the shape of `cdyn equilibria --json`).

    Raises
    ------
    SpecError
        For time-dependent systems.
    """
    system = ConstrainedSystem(spec)
    if not system.is_autonomous:
        raise SpecError(spec.source, [Problem(
            "spec", "the system depends on t explicitly; equilibria need an autonomous "
            "system (M, Q, phi and psi free of t)", None)])
    problem, sets, notes = find_equilibria(system)
    analysis = StabilityAnalysis(problem)
    out_sets = []
    for s in sets:
        c = analysis.classify(s)
        reason = c.reason
        if problem.notes:
            reason += "; " + "; ".join(problem.notes)
        ld = lagrange_dirichlet(problem, s)
        if ld:
            reason += "; " + ld
        if s.source == "numeric":
            reason += "; found numerically (not by the symbolic solve)"
        out_sets.append({
            "kind": s.kind,
            "dimension": s.dimension,
            "point": s.point(),
            "equations": [sp.sstr(e) for e in s.equations],
            "parameters": [str(p) for p in s.parameters],
            "parametrization": ({str(k): sp.sstr(v) for k, v in s.parametrization.items()}
                                if s.kind == "continuum" and s.source == "symbolic" else None),
            "characteristic_polynomial": sp.sstr(c.polynomial),
            "zero_roots": c.zero_roots,
            "verdict": c.verdict,
            "reason": reason,
            "regions": [{"parameter": r.parameter, "from": r.low, "to": r.high,
                         "verdict": r.verdict} for r in c.regions],
            "_shape": s.shape,
        })
    doc = {"spec": spec.name, "n": system.n, "h": system.h, "u": system.u, "m": system.m,
           "sets": out_sets}
    return doc, notes


def public(doc: dict) -> dict:
    """The document without internal keys (exactly the published JSON shape)."""
    return {**doc, "sets": [{k: v for k, v in s.items() if not k.startswith("_")}
                            for s in doc["sets"]]}


def format_table(doc: dict, notes: list[str]) -> str:
    lines = [f"{doc['spec']}: n = {doc['n']}, h = {doc['h']}, u = {doc['u']}, m = {doc['m']}; "
             f"{len(doc['sets'])} equilibrium set(s)"]
    if not doc["sets"]:
        lines.append("  no equilibria")
    header = f"  {'#':>2}  {'kind':<10} {'dim':>3}  {'where':<40} {'zeros':>5}  verdict"
    if doc["sets"]:
        lines.append(header)
    for i, s in enumerate(doc["sets"]):
        if s["point"] is not None:
            where = ", ".join(f"{k}={v:.6g}" for k, v in s["point"].items())
        else:
            where = f"{s['_shape']}: " + ", ".join(f"{e} = 0" for e in s["equations"])
        lines.append(f"  {i:>2}  {s['kind']:<10} {s['dimension']:>3}  {where:<40} "
                     f"{s['zero_roots']:>5}  {s['verdict']}")
        lines.append(f"      char. polynomial: {s['characteristic_polynomial']}")
        for r in s["regions"]:
            lo = "-inf" if r["from"] is None else f"{r['from']:.10g}"
            hi = "inf" if r["to"] is None else f"{r['to']:.10g}"
            lines.append(f"      {r['parameter']} in ({lo}, {hi}): {r['verdict']}")
        lines.append(f"      reason: {s['reason']}")
    for note in notes:
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def write(doc: dict, notes: list[str], path: Path, spec: Spec) -> None:
    path = Path(path)
    data = public(doc)
    if path.suffix == ".json":
        from cdyn.engine.io.hdf5 import write_text_atomic

        write_text_atomic(path, json.dumps(data, indent=2))
        return
    if path.suffix not in (".h5", ".hdf5"):
        raise UsageError(f"-o: unknown output type '{path.suffix}' (use .json or .h5)")
    from cdyn.engine.io.hdf5 import set_attrs, write_atomic

    def fill(f):
        set_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION, "spec_name": spec.name,
                      "spec_text": spec.text, "n": doc["n"], "h": doc["h"], "u": doc["u"],
                      "m": doc["m"], "document": json.dumps(data), "notes": "; ".join(notes)})
        for i, s in enumerate(data["sets"]):
            g = f.create_group(f"sets/{i}")
            set_attrs(g, {k: (json.dumps(v) if isinstance(v, list | dict) else v)
                          for k, v in s.items() if v is not None})

    write_atomic(path, fill)
