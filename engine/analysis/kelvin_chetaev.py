"""The Kelvin-Chetaev instability theorem at an isolated equilibrium: where W = V - T0 has
no local minimum on the constraint manifold and the dissipation is complete, the
equilibrium is unstable.

Hypotheses: only holonomic constraints, free of t (the theorem is not true for
nonholonomic systems in general), a potential V - T0, an isolated equilibrium, Q_nc
dissipative with complete dissipation (q_dot^T Q_nc < 0 for every allowed q_dot != 0), and
no local minimum of W at the point: a negative eigenvalue of the restricted Hessian, or
higher-order terms along its null directions that take negative values (or are odd).
Conclusion: the Jacobi integral decreases along every motion off the equilibrium and
takes values below W(q*) arbitrarily close to it, so motions started there cannot stay
near it: unstable. Undamped saddles are left to the linearisation (a positive root).
"""

from __future__ import annotations

from cdyn.engine.analysis.energy_forces import DISSIPATIVE, EnergyModel
from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.lagrange_dirichlet import checked, isolated_hypothesis
from cdyn.engine.analysis.strict_minimum import NOT_MINIMUM
from cdyn.engine.analysis.verdicts import (
    CONCLUDES_UNSTABLE,
    KELVIN_CHETAEV,
    Hypothesis,
    TheoremResult,
    not_applicable,
)


def kelvin_chetaev(energy: EnergyModel, s: EquilibriumSet) -> TheoremResult:
    """The Kelvin-Chetaev instability test at ``s``."""
    system = energy.system
    holonomic = Hypothesis("only holonomic constraints", system.u == 0,
                           f"u = {system.u} nonholonomic constraint(s)" if system.u else "u = 0")
    forces = Hypothesis("Q_nc dissipative", energy.kind == DISSIPATIVE,
                        energy.describe_forces())
    hyps, ok = checked(isolated_hypothesis(s), holonomic, energy.catastatic,
                       energy.potential_hypothesis(), forces)
    if not ok:
        return not_applicable(KELVIN_CHETAEV, hyps)
    complete = energy.complete_dissipation(dict(s.parametrization))
    hyps, ok = checked(*hyps, complete)
    if not ok:
        return not_applicable(KELVIN_CHETAEV, hyps)
    test = energy.minimum_at(s)
    no_minimum = Hypothesis("no local minimum of V - T0 on the constraint manifold",
                            test.kind == NOT_MINIMUM, test.detail)
    hyps = hyps + (no_minimum,)
    if not no_minimum.met:
        return TheoremResult(KELVIN_CHETAEV, False, None, test.detail, test.eigenvalues, hyps)
    return TheoremResult(KELVIN_CHETAEV, True, CONCLUDES_UNSTABLE,
                         f"{test.detail}, with complete dissipation ({complete.detail}): "
                         "unstable", test.eigenvalues, hyps)
