"""`cdyn equilibria`: find the equilibrium sets and classify them; the JSON document.

Each set gets a :class:`SetVerdict` (the Main Result and the Lagrange-Dirichlet test as
data); its ``reason`` text is made from those fields, and the document also stores the
Lagrange-Dirichlet result as the object ``lagrange_dirichlet`` for programs to read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from cdyn.engine.analysis.equilibria import EquilibriumProblem, EquilibriumSet, find_equilibria
from cdyn.engine.analysis.lagrange_dirichlet import lagrange_dirichlet
from cdyn.engine.analysis.stability import StabilityAnalysis, StabilityResult
from cdyn.engine.analysis.verdicts import TheoremResult
from cdyn.engine.errors import Problem, SpecError, UsageError
from cdyn.engine.io.hdf5 import set_attrs, write_atomic, write_text_atomic
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import Spec

FORMAT = "cdyn.equilibria"
FORMAT_VERSION = 1


#: The sentence added to the reason of a set that only the numeric search found.
NUMERIC_SOURCE_NOTE = "found numerically (not by the symbolic solve)"
#: Separator of the sentences of a reason text.
REASON_SEPARATOR = "; "


@dataclass(frozen=True)
class SetVerdict:
    """Everything `cdyn equilibria` concludes about one equilibrium set.

    Attributes
    ----------
    stability : StabilityResult
        The Main Result on the set, with its characteristic polynomial and regions.
    lagrange_dirichlet : TheoremResult
        The Lagrange-Dirichlet test (``hypotheses_met`` False where it does not apply).
    problem_notes : tuple of str
        Caveats of the whole problem (e.g. psi(q, 0) does not vanish).
    numeric : bool
        Whether only the numeric search found the set.
    """

    stability: StabilityResult
    lagrange_dirichlet: TheoremResult
    problem_notes: tuple[str, ...] = ()
    numeric: bool = False

    @property
    def verdict(self) -> str:
        return self.stability.verdict

    @property
    def reason(self) -> str:
        """The reason text users see, made from the fields above."""
        parts = [self.stability.reason, *self.problem_notes]
        sentence = self.lagrange_dirichlet.sentence()
        if sentence:
            parts.append(sentence)
        if self.numeric:
            parts.append(NUMERIC_SOURCE_NOTE)
        return REASON_SEPARATOR.join(parts)


def classify_set(problem: EquilibriumProblem, analysis: StabilityAnalysis,
                 s: EquilibriumSet) -> SetVerdict:
    """The Main Result and the Lagrange-Dirichlet test on one set."""
    return SetVerdict(analysis.classify(s), lagrange_dirichlet(problem, s),
                      tuple(problem.notes), s.source == "numeric")


def set_entry(s: EquilibriumSet, verdict: SetVerdict) -> dict:
    """The document entry of one set (keys starting with '_' are internal)."""
    c = verdict.stability
    return {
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
        "reason": verdict.reason,
        "regions": [{"parameter": r.parameter, "from": r.low, "to": r.high,
                     "verdict": r.verdict} for r in c.regions],
        "lagrange_dirichlet": verdict.lagrange_dirichlet.to_json(),
        "_shape": s.shape,
    }


def analyze(spec: Spec) -> tuple[dict, list[str]]:
    """The equilibria document (the shape of `cdyn equilibria --json`) and its notes.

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
    out_sets = [set_entry(s, classify_set(problem, analysis, s)) for s in sets]
    doc = {"spec": spec.name, "n": system.n, "h": system.h, "u": system.u, "m": system.m,
           "sets": out_sets}
    return doc, notes


def public(doc: dict) -> dict:
    """The document without internal keys (exactly the published JSON shape)."""
    return {**doc, "sets": [{k: v for k, v in s.items() if not k.startswith("_")}
                            for s in doc["sets"]]}


def format_table(doc: dict, notes: list[str]) -> str:
    """The text table `cdyn equilibria` prints."""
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
    """Write the published document to ``path``: JSON (.json) or HDF5 (.h5, .hdf5: the
    document as an attribute and one group of attributes per set)."""
    path = Path(path)
    data = public(doc)
    if path.suffix == ".json":
        write_text_atomic(path, json.dumps(data, indent=2))
        return
    if path.suffix not in (".h5", ".hdf5"):
        raise UsageError(f"-o: unknown output type '{path.suffix}' (use .json or .h5)")
    def fill(f):
        set_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION, "spec_name": spec.name,
                      "spec_text": spec.text, "n": doc["n"], "h": doc["h"], "u": doc["u"],
                      "m": doc["m"], "document": json.dumps(data), "notes": "; ".join(notes)})
        for i, s in enumerate(data["sets"]):
            g = f.create_group(f"sets/{i}")
            set_attrs(g, {k: (json.dumps(v) if isinstance(v, list | dict) else v)
                          for k, v in s.items() if v is not None})

    write_atomic(path, fill)
