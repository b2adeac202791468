"""The set form of Lagrange-Dirichlet along a continuum of equilibria (Morse-Bott).

On a continuum no point is a strict minimum (W = V - T0 is constant along the set), but
the *set* can be a minimum manifold: W restricted to the holonomic constraint manifold
has the continuum as a critical manifold whose Hessian is positive definite across it
(exactly dim(set) zero eigenvalues, all others positive: a Morse-Bott minimum). Then
W - W(set) >= c dist^2 on a neighbourhood of each compact piece of the set, and with the
Jacobi integral T2 + W conserved or decreasing (catastatic constraints, Q_nc zero,
gyroscopic or dissipative), motions starting close enough to the set stay close to it:
the set is stable. It is not a claim that motions tend to one equilibrium of the set.

Hypotheses checked: a one-parameter continuum found by the symbolic solve, catastatic
constraints, a potential V - T0, Q_nc zero, gyroscopic or dissipative, W constant along
the set (symbolically), and at points of the set a vanishing restricted gradient and a
positive-definite transverse Hessian. Along the set's parameter the stretches where the
transverse Hessian stays positive definite are found as the Main Result's are (samples in
each stretch, bisection where the result changes); their ends are the boundaries where the
theorem stops holding.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from cdyn.engine.analysis.energy_forces import DISSIPATIVE, GYROSCOPIC, NO_FORCES, EnergyModel
from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.lagrange_dirichlet import checked
from cdyn.engine.analysis.stability import _bisect, _samples
from cdyn.engine.analysis.verdicts import (
    CONCLUDES_STABLE,
    MORSE_BOTT,
    Hypothesis,
    TheoremResult,
    not_applicable,
)

#: Restricted gradients and Hessian eigenvalues below this (relative, at least 1) are zero.
ZERO_TOL = 1e-9


def morse_bott(energy: EnergyModel, s: EquilibriumSet) -> TheoremResult:
    """The Morse-Bott set-stability test on the continuum ``s``."""
    one_param = s.kind == "continuum" and s.source == "symbolic" and len(s.parameters) == 1
    shape = Hypothesis("a one-parameter continuum (symbolic)", one_param,
                       f"{s.kind}, dimension {s.dimension}, {s.source}")
    hyps, ok = checked(shape, energy.catastatic, energy.potential_hypothesis(),
                       energy.forces_hypothesis((NO_FORCES, GYROSCOPIC, DISSIPATIVE)))
    if not ok:
        return not_applicable(MORSE_BOTT, hyps)
    param = s.parameters[0]
    W_on_set = sp.simplify(sp.diff(energy.W.xreplace(s.parametrization), param))
    constant = Hypothesis("V - T0 constant along the set", W_on_set == 0,
                          "d(V - T0)/d" + str(param) + " = " + sp.sstr(W_on_set))
    hyps, ok = checked(*hyps, constant)
    if not ok:
        return not_applicable(MORSE_BOTT, hyps)
    details: dict[bool, str] = {}

    def holds(x: float) -> bool:
        point = {c: v.xreplace({param: sp.Float(x, 30)}) for c, v in s.parametrization.items()}
        ok, detail = _transverse_minimum(energy, point, s.dimension)
        details.setdefault(ok, detail)
        return ok

    low, high = s.ranges.get(param, (None, None))
    xs = _samples(low, high)
    values = [holds(x) for x in xs]
    pieces: list[tuple[float | None, float | None, bool]] = []
    start = low
    for (x0, v0), (x1, v1) in zip(zip(xs, values, strict=True),
                                  zip(xs[1:], values[1:], strict=True), strict=False):
        if v0 != v1:
            cut = _bisect(holds, x0, x1, v0)
            pieces.append((start, cut, v0))
            start = cut
    pieces.append((start, high, values[-1]))
    everywhere = all(ok for _, _, ok in pieces)
    hyps = hyps + (Hypothesis("critical manifold with positive-definite transverse Hessian",
                              everywhere, details.get(everywhere, "")),)
    if everywhere:
        return TheoremResult(MORSE_BOTT, True, CONCLUDES_STABLE,
                             f"{details[True]} all along the set: the set is stable (motions "
                             "starting near it stay near it)", (), hyps, tuple(pieces))
    if not any(ok for _, _, ok in pieces):
        return TheoremResult(MORSE_BOTT, True, None, details[False] + "; the theorem gives "
                             "no stability", (), hyps, tuple(pieces))
    shown = "; ".join(f"{str(param)} in ({_e(a, '-inf')}, {_e(b, 'inf')})"
                      for a, b, ok in pieces if ok)
    return TheoremResult(MORSE_BOTT, True, None,
                         f"the set is stable where {details[True]}: {shown}", (), hyps,
                         tuple(pieces))


def _transverse_minimum(energy: EnergyModel, point: dict, dimension: int
                        ) -> tuple[bool, str]:
    """Whether W restricted to the holonomic manifold has a critical point at ``point``
    with exactly ``dimension`` zero Hessian eigenvalues and all others positive."""
    system = energy.system
    q = system.q
    subs = system.parameter_substitution()
    values = {c: float(sp.N(v, 30)) for c, v in point.items()}
    W = energy.W
    grad = np.array([float(sp.diff(W, c).xreplace(values)) for c in q])
    hess = np.array([[float(sp.diff(W, a, b).xreplace(values)) for b in q] for a in q])
    Z = energy.tangent_basis(values, holonomic_only=True)
    if system.h:
        phi = [e.xreplace(subs) for e in system.phi]
        J = np.array([[float(sp.diff(f, c).xreplace(values)) for c in q] for f in phi])
        mu, *_ = np.linalg.lstsq(J.T, grad, rcond=None)
        for k, f in enumerate(phi):
            hess = hess - mu[k] * np.array([[float(sp.diff(f, a, b).xreplace(values))
                                              for b in q] for a in q])
    g = Z.T @ grad
    eig = np.linalg.eigvalsh(Z.T @ hess @ Z) if Z.shape[1] else np.zeros(0)
    scale = ZERO_TOL * max(1.0, float(np.abs(eig).max(initial=0.0)), float(np.abs(grad).max()))
    shown = ", ".join(f"{e:.6g}" for e in eig)
    if np.abs(g).max(initial=0.0) > scale:
        return False, ("not a critical manifold of V - T0 on the constraint manifold "
                       f"(restricted gradient {np.abs(g).max():.3g})")
    zeros = int((np.abs(eig) <= scale).sum())
    positive = int((eig > scale).sum())
    if zeros == dimension and positive == len(eig) - dimension:
        return True, ("V - T0 has a Morse-Bott minimum along the set (restricted Hessian "
                      f"eigenvalues {shown}: positive across the set)")
    return False, f"the transverse Hessian is not positive definite (eigenvalues {shown})"


def _e(x, infinite: str) -> str:
    return infinite if x is None else f"{x:.10g}"
