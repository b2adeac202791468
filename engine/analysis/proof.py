"""The verdict of an equilibrium set: the strongest result that a test proves.

Where the paper's Main Result (the linearisation) decides, its verdict stands and its
``proof`` is :data:`~.verdicts.LINEARISATION`; a theorem that proves the same verdict is
listed beside it. Where it is inconclusive, a test whose hypotheses hold decides: the exact
test of a linear system first (:mod:`.linear_system`), then the instability theorem, then
Kelvin-Tait-Chetaev, Lagrange-Dirichlet and, along a continuum, the Morse-Bott set form on
the stretches where it holds. A theorem whose proven verdict contradicts a decided
linearisation is reported as a conflict (it would be a bug: both are proofs).
"""

from __future__ import annotations

from dataclasses import dataclass

from cdyn.engine.analysis.stability import StabilityResult
from cdyn.engine.analysis.verdicts import (
    INCONCLUSIVE,
    LINEAR_SYSTEM,
    LINEARISATION,
    MORSE_BOTT,
    SEVERITY,
    STABLE,
    STABLE_VERDICTS,
    TheoremResult,
)


@dataclass(frozen=True)
class ProvenRegion:
    """A stretch (low, high) of a one-parameter set (None: unbounded) with its verdict and
    the test that proves it (None when inconclusive)."""

    parameter: str
    low: float | None
    high: float | None
    verdict: str
    proof: str | None

    def to_json(self) -> dict:
        return {"parameter": self.parameter, "from": self.low, "to": self.high,
                "verdict": self.verdict, "proof": self.proof}


@dataclass(frozen=True)
class Decision:
    """The set's verdict, what proves it, and every other test that proves it too.

    Attributes
    ----------
    verdict : str
    proof : str or None
        The deciding test (None for "inconclusive").
    proofs : tuple of str
        Every test that proves the verdict (``proof`` first).
    regions : tuple of ProvenRegion
    conflicts : tuple of str
        Theorems whose proven verdict contradicts the linearisation.
    """

    verdict: str
    proof: str | None
    proofs: tuple[str, ...]
    regions: tuple[ProvenRegion, ...] = ()
    conflicts: tuple[str, ...] = ()


def _compatible(a: str, b: str) -> bool:
    return a == b or (a in STABLE_VERDICTS and b in STABLE_VERDICTS)


def _agrees(t: TheoremResult, first: TheoremResult) -> bool:
    """Whether two proven results are compatible. The Morse-Bott set form proves that the
    *set* is stable; a linear system whose only instability is drift along the set
    (:attr:`~.verdicts.TheoremResult.drift_only`) has unstable *points* on a stable set:
    both hold."""
    if {t.theorem, first.theorem} == {MORSE_BOTT, LINEAR_SYSTEM}:
        linear = t if t.theorem == LINEAR_SYSTEM else first
        if linear.drift_only:
            return True
    return _compatible(t.verdict, first.verdict)


def decide(stability: StabilityResult, theorems: tuple[TheoremResult, ...],
           parameter: str = "") -> Decision:
    """Combine the Main Result and the theorems (in the order of preference) on one set
    (``parameter``: the name of a one-parameter set's parameter)."""
    morse = next((t for t in theorems if t.theorem == MORSE_BOTT and t.hypotheses_met
                  and t.regions), None)
    # A linear system is decided at every point of the set alike (J is constant): the
    # stretches of Morse-Bott do not split it.
    linear = any(t.theorem == LINEAR_SYSTEM and t.verdict is not None for t in theorems)
    if stability.regions or (morse is not None and stability.verdict == INCONCLUSIVE
                             and not linear):
        return _decide_regions(stability, morse, parameter)
    proven = [t for t in theorems if t.verdict is not None]
    verdict = stability.verdict
    if verdict != INCONCLUSIVE:
        conflicts = tuple(f"{t.theorem} proves '{t.verdict}' where the linearisation gives "
                          f"'{verdict}'" for t in proven if not _compatible(t.verdict, verdict))
        same = tuple(t.theorem for t in proven if t.verdict == verdict)
        return Decision(verdict, LINEARISATION, (LINEARISATION, *same), (), conflicts)
    if not proven:
        return Decision(INCONCLUSIVE, None, ())
    first = proven[0]
    conflicts = tuple(f"{t.theorem} proves '{t.verdict}' where {first.theorem} proves "
                      f"'{first.verdict}'" for t in proven[1:] if not _agrees(t, first))
    same = tuple(t.theorem for t in proven if t.verdict == first.verdict)
    return Decision(first.verdict, first.theorem, same, (), conflicts)


def _decide_regions(stability: StabilityResult, morse: TheoremResult | None,
                    name: str) -> Decision:
    """Region by region along a one-parameter set: the linearisation where it decides,
    Morse-Bott on the inconclusive stretches where it holds."""
    if stability.regions:
        base = [(r.parameter, r.low, r.high, r.verdict) for r in stability.regions]
    else:
        # The set's own range (e.g. a circle's angle in (0, 2 pi)) is the theorem's.
        base = [(name, morse.regions[0][0], morse.regions[-1][1], stability.verdict)]
    holding = [(a, b) for a, b, ok in (morse.regions if morse else ()) if ok]
    cuts = sorted({x for a, b in holding for x in (a, b) if x is not None})
    regions: list[ProvenRegion] = []
    conflicts: list[str] = []
    for parameter, low, high, verdict in base:
        edges = [low] + [c for c in cuts if _inside(c, low, high)] + [high]
        for a, b in zip(edges, edges[1:], strict=False):
            covered = any(_within(a, b, lo, hi) for lo, hi in holding)
            if verdict != INCONCLUSIVE:
                if covered and not _compatible(verdict, STABLE):
                    conflicts.append(f"{MORSE_BOTT} proves '{STABLE}' where the "
                                     f"linearisation gives '{verdict}' ({parameter} in "
                                     f"({a}, {b}))")
                piece = ProvenRegion(parameter, a, b, verdict, LINEARISATION)
            elif covered:
                piece = ProvenRegion(parameter, a, b, STABLE, MORSE_BOTT)
            else:
                piece = ProvenRegion(parameter, a, b, INCONCLUSIVE, None)
            if regions and (regions[-1].verdict, regions[-1].proof) == (piece.verdict,
                                                                      piece.proof):
                piece = ProvenRegion(parameter, regions[-1].low, b, piece.verdict, piece.proof)
                regions[-1] = piece
            else:
                regions.append(piece)
    worst = max((r.verdict for r in regions), key=SEVERITY.get)
    proofs = tuple(dict.fromkeys(r.proof for r in regions if r.verdict == worst and r.proof))
    proof = " and ".join(proofs) if proofs else None
    if len(regions) == 1:
        regions = [] if not stability.regions else regions
    return Decision(worst, proof, proofs, tuple(regions), tuple(conflicts))


def _inside(x: float, low, high) -> bool:
    return (low is None or x > low) and (high is None or x < high)


def _within(a, b, lo, hi) -> bool:
    """Whether the stretch (a, b) lies inside (lo, hi) (None: unbounded)."""
    left = lo is None or (a is not None and a >= lo)
    right = hi is None or (b is not None and b <= hi)
    return left and right
