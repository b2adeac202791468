"""The Kelvin-Tait-Chetaev theorems at an isolated equilibrium: gyroscopic forces and
dissipation added to a strict minimum of W = V - T0 keep it stable; with complete
dissipation it is asymptotically stable.

Hypotheses: catastatic constraints, a potential V - T0, an isolated equilibrium that is a
strict minimum of W on the constraint manifold, and Q_nc (not zero: that case is
Lagrange-Dirichlet's) gyroscopic or dissipative, q_dot^T Q_nc <= 0 near the equilibrium.
Conclusion: the Jacobi integral T2 + W does not increase and has a strict minimum at
(q*, 0): stable. With complete dissipation (q_dot^T Q_nc < 0 for every allowed q_dot != 0)
the largest invariant set where it stays constant is the equilibrium itself (q_dot = 0 on
it, so q is an equilibrium, and it is isolated): asymptotically stable (LaSalle,
Barbashin-Krasovskii).
"""

from __future__ import annotations

from cdyn.engine.analysis.energy_forces import DISSIPATIVE, GYROSCOPIC, EnergyModel
from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.lagrange_dirichlet import checked, isolated_hypothesis
from cdyn.engine.analysis.strict_minimum import STRICT
from cdyn.engine.analysis.verdicts import (
    CONCLUDES_ASYMPTOTIC,
    CONCLUDES_STABLE,
    KELVIN_TAIT_CHETAEV,
    Hypothesis,
    TheoremResult,
    not_applicable,
)


def kelvin_tait_chetaev(energy: EnergyModel, s: EquilibriumSet) -> TheoremResult:
    """The Kelvin-Tait-Chetaev test at ``s``."""
    point = dict(s.parametrization)
    complete = energy.complete_dissipation(point) if energy.kind == DISSIPATIVE else None
    forces = energy.forces_hypothesis((GYROSCOPIC, DISSIPATIVE))
    if complete is not None and complete.met and not forces.met:
        # Complete dissipation at the point holds nearby too (continuity), which is all
        # the theorem needs; the global semidefiniteness check is then not required.
        forces = Hypothesis(forces.name, True, energy.describe_forces())
    hyps, ok = checked(isolated_hypothesis(s), energy.catastatic,
                       energy.potential_hypothesis(), forces)
    if not ok:
        return not_applicable(KELVIN_TAIT_CHETAEV, hyps)
    test = energy.minimum_at(s)
    minimum = Hypothesis("strict minimum of V - T0 on the constraint manifold",
                         test.kind == STRICT, test.detail)
    hyps = hyps + (minimum,)
    if not minimum.met:
        return TheoremResult(KELVIN_TAIT_CHETAEV, False, None, test.detail,
                             test.eigenvalues, hyps)
    if complete is not None:
        hyps = hyps + (complete,)
    if complete is not None and complete.met:
        return TheoremResult(KELVIN_TAIT_CHETAEV, True, CONCLUDES_ASYMPTOTIC,
                             f"{test.detail}, with complete dissipation ({complete.detail}): "
                             "asymptotically stable (LaSalle)", test.eigenvalues, hyps)
    kind = "gyroscopic forces" if energy.kind == GYROSCOPIC else "dissipation"
    return TheoremResult(KELVIN_TAIT_CHETAEV, True, CONCLUDES_STABLE,
                         f"{test.detail}, with {kind}: stable", test.eigenvalues, hyps)
