"""The Lagrange-Dirichlet theorem at an isolated equilibrium: a strict minimum of the
amended potential W = V - T0 on the constraint manifold proves stability where the Main
Result may stay undecided.

Hypotheses (checked after parameter substitution, :mod:`.energy_forces`): catastatic
constraints, a potential V - T0, Q_nc = 0 (no forces but -dV/dq and those of T), an
isolated equilibrium. Conclusion: the Jacobi integral T2 + W is conserved and has a strict
minimum at (q*, 0), so it is a Lyapunov function: stable. "Strict" is decided by the
restricted Hessian and, where it is singular, by the higher-order terms along its null
directions (:mod:`.strict_minimum`).
"""

from __future__ import annotations

from cdyn.engine.analysis.energy_forces import NO_FORCES, EnergyModel
from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.strict_minimum import STRICT
from cdyn.engine.analysis.verdicts import (
    CONCLUDES_STABLE,
    LAGRANGE_DIRICHLET,
    Hypothesis,
    TheoremResult,
    not_applicable,
)


def isolated_hypothesis(s: EquilibriumSet) -> Hypothesis:
    return Hypothesis("isolated equilibrium", s.kind == "isolated",
                      "an isolated point" if s.kind == "isolated" else
                      f"a {s.dimension}-dimensional continuum")


def checked(*hypotheses: Hypothesis) -> tuple[tuple[Hypothesis, ...], bool]:
    """The hypotheses up to and including the first that fails, and whether all hold."""
    out = []
    for h in hypotheses:
        out.append(h)
        if not h.met:
            return tuple(out), False
    return tuple(out), True


def lagrange_dirichlet(energy: EnergyModel, s: EquilibriumSet) -> TheoremResult:
    """The Lagrange-Dirichlet test at ``s``."""
    hyps, ok = checked(isolated_hypothesis(s), energy.catastatic,
                       energy.potential_hypothesis(), energy.forces_hypothesis((NO_FORCES,)))
    if not ok:
        return not_applicable(LAGRANGE_DIRICHLET, hyps)
    test = energy.minimum_at(s)
    if test.kind == STRICT:
        return TheoremResult(LAGRANGE_DIRICHLET, True, CONCLUDES_STABLE,
                             test.detail + ": stable", test.eigenvalues, hyps)
    return TheoremResult(LAGRANGE_DIRICHLET, True, None,
                         test.detail + "; the theorem gives no stability", test.eigenvalues,
                         hyps)
