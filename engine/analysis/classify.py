"""`cdyn equilibria`: find the equilibrium sets and classify them; the JSON document.

Each set gets a :class:`SetVerdict`: the Main Result, the energy theorems (each a
:class:`~.verdicts.TheoremResult`) and the :class:`~.proof.Decision` that combines them
(the verdict is the strongest result proven, its ``proof`` the test that proves it). The
``reason`` text is made from those fields; the document stores them as data for programs
to read: ``verdict``, ``proof``, ``proofs``, ``main_result`` (the linearisation's verdict),
``theorems`` and, as before, ``lagrange_dirichlet``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import sympy as sp

from cdyn.engine.analysis.energy_forces import EnergyModel, energy_model
from cdyn.engine.analysis.equilibria import EquilibriumProblem, EquilibriumSet, find_equilibria
from cdyn.engine.analysis.kelvin_chetaev import kelvin_chetaev
from cdyn.engine.analysis.kelvin_tait_chetaev import kelvin_tait_chetaev
from cdyn.engine.analysis.lagrange_dirichlet import lagrange_dirichlet
from cdyn.engine.analysis.linear_system import (
    critical_case_sentence,
    linear_model,
    linear_system,
)
from cdyn.engine.analysis.morse_bott import morse_bott
from cdyn.engine.analysis.proof import Decision, decide
from cdyn.engine.analysis.roots import format_root
from cdyn.engine.analysis.stability import (
    NO_LINEARISATION,
    StabilityAnalysis,
    StabilityResult,
)
from cdyn.engine.analysis.verdicts import (
    INCONCLUSIVE,
    LAGRANGE_DIRICHLET,
    LINEAR_SYSTEM,
    TheoremResult,
)
from cdyn.engine.errors import Problem, SpecError
from cdyn.engine.io.hdf5 import set_attrs, write_document
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import Spec

if TYPE_CHECKING:  # the runs of --verify are imported only when asked
    from cdyn.engine.analysis.verify import VerifyOptions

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
    theorems : tuple of TheoremResult
        The exact test of a linear system, then the energy theorems, in the order of
        preference (linear system, instability, Kelvin-Tait-Chetaev, Lagrange-Dirichlet,
        Morse-Bott); ``hypotheses_met`` False where one does not apply.
    decision : Decision
        The verdict proven and by what.
    problem_notes : tuple of str
        Caveats of the whole problem (e.g. psi(q, 0) does not vanish).
    numeric : bool
        Whether only the numeric search found the set.
    """

    stability: StabilityResult
    theorems: tuple[TheoremResult, ...]
    decision: Decision
    problem_notes: tuple[str, ...] = ()
    numeric: bool = False

    @property
    def verdict(self) -> str:
        return self.decision.verdict

    @property
    def lagrange_dirichlet(self) -> TheoremResult:
        return next(t for t in self.theorems if t.theorem == LAGRANGE_DIRICHLET)

    @property
    def reason(self) -> str:
        """The reason text users see, made from the fields above (the Lagrange-Dirichlet
        sentence last among the theorems)."""
        parts = [self.stability.reason, *self.problem_notes]
        ordered = [t for t in self.theorems if t.theorem != LAGRANGE_DIRICHLET]
        for t in (*ordered, self.lagrange_dirichlet):
            sentence = t.sentence()
            if sentence:
                parts.append(sentence)
        linear = next((t for t in self.theorems if t.theorem == LINEAR_SYSTEM), None)
        if (self.verdict == INCONCLUSIVE and linear is not None and not linear.hypotheses_met
                and linear.hypotheses
                and not self.stability.reason.startswith(NO_LINEARISATION)):
            # Say why the critical case stays open: the roots on the axis decide only for
            # a linear system.
            parts.append(critical_case_sentence(linear))
        parts.extend(f"CONFLICT (please report): {c}" for c in self.decision.conflicts)
        if self.numeric:
            parts.append(NUMERIC_SOURCE_NOTE)
        return REASON_SEPARATOR.join(parts)


#: The energy theorems, in the order in which they may decide an inconclusive set.
THEOREMS = (kelvin_chetaev, kelvin_tait_chetaev, lagrange_dirichlet, morse_bott)


def classify_set(problem: EquilibriumProblem, analysis: StabilityAnalysis,
                 energy: EnergyModel, s: EquilibriumSet,
                 linear: TheoremResult | None = None) -> SetVerdict:
    """The Main Result, the linear-system test (``linear``: its result, the same for every
    set; computed here when not given) and the energy theorems on one set, and the verdict
    they prove."""
    stability = analysis.classify(s)
    if linear is None:
        linear = linear_system(linear_model(analysis))
    theorems = (linear, *(test(energy, s) for test in THEOREMS))
    parameter = str(s.parameters[0]) if len(s.parameters) == 1 else ""
    return SetVerdict(stability, theorems, decide(stability, theorems, parameter),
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
        "roots": [{"re": r.real, "im": r.imag, "multiplicity": k} for r, k in c.roots],
        "verdict": verdict.verdict,
        "proof": verdict.decision.proof,
        "proofs": list(verdict.decision.proofs),
        "main_result": c.verdict,
        "reason": verdict.reason,
        "regions": [r.to_json() for r in verdict.decision.regions],
        "lagrange_dirichlet": verdict.lagrange_dirichlet.to_json(),
        "theorems": [t.to_json() for t in verdict.theorems],
        "_shape": s.shape,
    }


def analyze(spec: Spec, verify: VerifyOptions | None = None) -> tuple[dict, list[str]]:
    """The equilibria document (the shape of `cdyn equilibria --json`) and its notes.

    With ``verify`` (``--verify``) each set also gets its ``evidence`` entry: perturbed
    runs from points of the set (see :mod:`~cdyn.engine.analysis.verify`); without it the
    document has no ``evidence`` key.

    Raises
    ------
    SpecError
        For time-dependent systems.
    """
    if spec.unilateral:  # one search per active set of the rows
        from cdyn.engine.analysis.unilateral_equilibria import contact_equilibria

        return contact_equilibria(spec, verify, analyze)
    system = ConstrainedSystem(spec)
    if not system.is_autonomous:
        raise SpecError(spec.source, [Problem(
            "spec", "the system depends on t explicitly; equilibria need an autonomous "
            "system (M, Q, phi and psi free of t)", None)])
    problem, sets, notes = find_equilibria(system)
    analysis = StabilityAnalysis(problem)
    energy = energy_model(system)
    linear = linear_system(linear_model(analysis)) if sets else None
    verdicts = [classify_set(problem, analysis, energy, s, linear) for s in sets]
    out_sets = [set_entry(s, v) for s, v in zip(sets, verdicts, strict=True)]
    if verify is not None:
        from cdyn.engine.analysis.verify import Verifier
        from cdyn.engine.numeric.lambdified import LambdifiedModel

        verifier = Verifier(spec, LambdifiedModel(system), analysis, verify)
        for i, (s, v, entry) in enumerate(zip(sets, verdicts, out_sets, strict=True)):
            entry["evidence"] = verifier.verify(i, s, v.stability.polynomial,
                                                entry["regions"])
    # The notes are part of the document, so every output form (table, --json, .json,
    # .h5) carries them.
    doc = {"spec": spec.name, "n": system.n, "h": system.h, "u": system.u, "m": system.m,
           "sets": out_sets, "notes": list(notes)}
    if spec.units:  # the spec's units (t, coordinates of each point, parameters of regions)
        doc["units"] = dict(spec.units)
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
    header = (f"  {'#':>2}  {'kind':<10} {'dim':>3}  {'where':<40} {'zeros':>5}  "
              f"{'verdict':<36}  proof")
    if doc["sets"]:
        lines.append(header)
    for i, s in enumerate(doc["sets"]):
        lines.append(f"  {i:>2}  {s['kind']:<10} {s['dimension']:>3}  {_where(s):<40} "
                     f"{s['zero_roots']:>5}  {s['verdict']:<36}  {s['proof'] or '-'}")
        lines.append(f"      char. polynomial: {s['characteristic_polynomial']}")
        if s.get("roots"):
            lines.append("      roots: " + ", ".join(
                format_root(complex(r["re"], r["im"]), r["multiplicity"]) for r in s["roots"]))
        for r in s["regions"]:
            lo = "-inf" if r["from"] is None else f"{r['from']:.10g}"
            hi = "inf" if r["to"] is None else f"{r['to']:.10g}"
            lines.append(f"      {r['parameter']} in ({lo}, {hi}): {r['verdict']}"
                         + (f" ({r['proof']})" if r.get("proof") else ""))
        lines.append(f"      reason: {s['reason']}")
        if "active" in s:  # a spec with unilateral rows: the rows held at g = 0
            lines.append("      active: " + (", ".join(
                f"{name} (force {s['contact_force'][name]:.6g})" for name in s["active"])
                or "none (every gap > 0)"))
        if "evidence" in s:
            lines.extend(evidence_lines(s["evidence"]))
    for note in notes:
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def evidence_lines(evidence: dict) -> list[str]:
    """The table lines of a set's ``evidence`` (--verify): the word of all runs, then one
    line per base point with its horizon and where that came from."""
    word = evidence["word"] + ("" if evidence.get("set_word") is None else
                               f" the point, {evidence['set_word']} the set")
    lines = [f"      evidence: {word} ({evidence['runs']} perturbed runs; "
             "simulation, not a proof)"]
    for p in evidence["points"]:
        where = ", ".join(f"{k}={v:.6g}" for k, v in p["where"].items())
        growth = p["growth"] + (" growth" if p["word"] == "leaves" else "")
        word = p["word"] + ("" if p.get("set_word") is None else
                            f" the point, {p['set_word']} the set")
        lines.append(f"        {p['label']} {where}: {word} ({growth}; max ratio "
                     f"{p['max_ratio']:.3g}, final {p['final_ratio']:.3g}; horizon "
                     f"{p['horizon']:.4g}: {p['horizon_source']})")
    return lines


def _where(s: dict) -> str:
    """The "where" column: a point's coordinates, or a set's shape and equations (a set
    without equations, such as a surface filling q-space, by its free parameters)."""
    if s["point"] is not None:
        return ", ".join(f"{k}={v:.6g}" for k, v in s["point"].items())
    if s["equations"]:
        return f"{s['_shape']}: " + ", ".join(f"{e} = 0" for e in s["equations"])
    if s["parameters"]:
        return f"{s['_shape']}: every " + ", ".join(s["parameters"]) + " (no equation)"
    return f"{s['_shape']}: numeric sample"


def write(doc: dict, notes: list[str], path: Path, spec: Spec) -> None:
    """Write the published document to ``path``: JSON (.json) or HDF5 (.h5, .hdf5: the
    document as an attribute and one group of attributes per set)."""
    data = public(doc)

    def fill(f):
        set_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION, "spec_name": spec.name,
                      "spec_text": spec.text, "n": doc["n"], "h": doc["h"], "u": doc["u"],
                      "m": doc["m"], "document": json.dumps(data), "notes": "; ".join(notes)})
        if "units" in data:
            f.attrs["units"] = json.dumps(data["units"], sort_keys=True)
        for i, s in enumerate(data["sets"]):
            g = f.create_group(f"sets/{i}")
            set_attrs(g, {k: (json.dumps(v) if isinstance(v, list | dict) else v)
                          for k, v in s.items() if v is not None})

    write_document(path, data, fill)
