"""What the energy theorems assume about a system, checked once per problem.

The energy theorems (Lagrange-Dirichlet, Kelvin-Tait-Chetaev, Kelvin-Chetaev, Morse-Bott)
concern Lagrange's equations of a kinetic energy T = T2 + T1 + T0 and a potential V,

    d/dt dT/dq_dot - dT/dq = -dV/dq + Q_nc   (plus ideal constraint forces),

whose Jacobi integral E = T2 + W, W = V - T0 (the *amended* potential), changes at the rate
q_dot^T Q_nc when the constraints are catastatic (phi and psi free of t, psi linear and
homogeneous in q_dot: the constraint forces do no work). Here Q_nc is what remains of the
model's Q after the forces of T and V are taken off:

    Q_nc = Q - (dT/dq - (d2T/dq_dot dq) q_dot) + dV/dq,

with T the spec's ``kinetic_energy``, or (1/2) q_dot^T M q_dot for a spec that gives
``mass`` (then Q_nc also holds minus the Coriolis forces that M(q) would have). Parameter
values are substituted first, so a force ``-c*x_dot`` with c = 0 is no force. Q_nc is
split by its degree in q_dot: Q_nc(q, 0) (position forces), the linear part whose skew
part is gyroscopic (no power) and whose symmetric part -D gives the dissipation
q_dot^T Q_nc = -q_dot^T D q_dot + (higher order).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.strict_minimum import MinimumTest, strict_minimum
from cdyn.engine.analysis.verdicts import Hypothesis
from cdyn.engine.model.lagrangian import kinetic_forces
from cdyn.engine.model.system import ConstrainedSystem, jacobian

#: Eigenvalues of the restricted dissipation matrix above this (relative to its largest
#: |eigenvalue|, at least 1) are positive: complete dissipation.
DISSIPATION_TOL = 1e-10

#: Kinds of Q_nc.
NO_FORCES = "none"
GYROSCOPIC = "gyroscopic"
DISSIPATIVE = "dissipative"
POSITION_FORCES = "position forces"
OTHER = "other"


@dataclass(frozen=True)
class EnergyModel:
    """The amended potential and the non-potential forces of a system, parameters
    substituted.

    Attributes
    ----------
    W : sympy.Expr or None
        V - T0 (None when the spec has neither a potential nor a T0).
    Q_nc : sympy.Matrix, shape (n, 1)
    D : sympy.Matrix, shape (n, n)
        The symmetric dissipation matrix: -(dQ_nc/dq_dot + its transpose)/2 at q_dot = 0.
    kind : str
        :data:`NO_FORCES`, :data:`GYROSCOPIC` (no power), :data:`DISSIPATIVE` (power a
        quadratic form -q_dot^T D q_dot plus higher order), :data:`POSITION_FORCES`
        (Q_nc(q, 0) not zero) or :data:`OTHER`.
    semidefinite_everywhere : bool
        D is free of q and positive semidefinite and the power has no higher-order terms:
        q_dot^T Q_nc <= 0 holds everywhere.
    catastatic : Hypothesis
        phi and psi free of t, psi linear and homogeneous in q_dot.
    B : sympy.Matrix, shape (u, n)
        d psi / d q_dot (psi = B(q) q_dot when catastatic).
    """

    system: ConstrainedSystem
    W: sp.Expr | None
    Q_nc: sp.Matrix
    D: sp.Matrix
    kind: str
    semidefinite_everywhere: bool
    catastatic: Hypothesis
    B: sp.Matrix
    _minima: dict = field(default_factory=dict, repr=False, compare=False)

    # --- hypotheses ----------------------------------------------------------------------
    def potential_hypothesis(self) -> Hypothesis:
        if self.W is None:
            return Hypothesis("a potential V - T0", False,
                              "the spec has no potential and no T0")
        return Hypothesis("a potential V - T0", True, f"V - T0 = {sp.sstr(self.W)}")

    def forces_hypothesis(self, allowed: tuple[str, ...]) -> Hypothesis:
        """Whether Q_nc is of one of the ``allowed`` kinds."""
        name = "Q_nc " + " or ".join({NO_FORCES: "= 0", GYROSCOPIC: "gyroscopic",
                                       DISSIPATIVE: "dissipative (q_dot^T Q_nc <= 0)"}[k]
                                      for k in allowed)
        detail = self.describe_forces()
        if self.kind not in allowed:
            return Hypothesis(name, False, detail)
        if self.kind == DISSIPATIVE and not self.semidefinite_everywhere:
            return Hypothesis(name, False, detail + "; q_dot^T Q_nc <= 0 is not verified "
                              "near the equilibrium (D depends on q or higher-order terms)")
        return Hypothesis(name, True, detail)

    def describe_forces(self) -> str:
        if self.kind == NO_FORCES:
            return "Q_nc = 0 after parameter substitution"
        shown = "[" + ", ".join(sp.sstr(f) for f in self.Q_nc) + "]"
        return {GYROSCOPIC: f"Q_nc = {shown} is gyroscopic (q_dot^T Q_nc = 0)",
                DISSIPATIVE: f"Q_nc = {shown}, q_dot^T Q_nc = -q_dot^T D q_dot + ...",
                POSITION_FORCES: f"Q_nc = {shown} does not vanish at rest (position "
                                 "forces: circulatory or constant)",
                OTHER: f"Q_nc = {shown} has a power q_dot^T Q_nc of no definite sign"
                }[self.kind]

    # --- at a point ----------------------------------------------------------------------
    def minimum_at(self, s: EquilibriumSet) -> MinimumTest:
        """The strict-minimum test of W on the holonomic manifold at the isolated set ``s``
        (computed once per set)."""
        key = id(s)
        if key not in self._minima:
            subs = self.system.parameter_substitution()
            phi = [sp.expand(e.xreplace(subs)) for e in self.system.phi]
            self._minima[key] = strict_minimum(self.W, phi, self.system.q,
                                               dict(s.parametrization),
                                               exact=s.source == "symbolic")
        return self._minima[key]

    def tangent_basis(self, point: dict, holonomic_only: bool = False) -> np.ndarray:
        """An orthonormal basis of the velocities allowed at ``point``: phi_q q_dot = 0
        and (unless ``holonomic_only``) B q_dot = 0. Shape (n, k)."""
        system = self.system
        subs = system.parameter_substitution()
        rows = list(system.phi_q.xreplace(subs).tolist()) if system.h else []
        if not holonomic_only and system.u:
            rows += self.B.tolist()
        if not rows:
            return np.eye(system.n)
        J = np.array([[float(sp.N(sp.sympify(e).xreplace(point), 30)) for e in row]
                      for row in rows], dtype=float)
        _, sv, vt = np.linalg.svd(J)
        rank = int((sv > 1e-10 * max(1.0, sv.max(initial=0.0))).sum())
        return vt[rank:].T

    def complete_dissipation(self, point: dict) -> Hypothesis:
        """Whether q_dot^T Q_nc < 0 for every allowed q_dot != 0 near ``point``: the
        dissipation matrix restricted to the allowed velocities is positive definite at
        the point (then also nearby, by continuity, with the higher-order terms dominated
        for small q_dot)."""
        name = "complete dissipation (q_dot^T Q_nc < 0 for allowed q_dot != 0)"
        if self.kind != DISSIPATIVE:
            return Hypothesis(name, False, self.describe_forces())
        Z = self.tangent_basis(point)
        if Z.shape[1] == 0:
            return Hypothesis(name, False, "no allowed velocities")
        D = np.array([[float(sp.N(e.xreplace(point), 30)) for e in row]
                      for row in self.D.tolist()], dtype=float)
        eig = np.linalg.eigvalsh(Z.T @ D @ Z)
        shown = ", ".join(f"{e:.6g}" for e in eig)
        ok = bool(eig.min() > DISSIPATION_TOL * max(1.0, np.abs(eig).max()))
        return Hypothesis(name, ok, f"restricted dissipation eigenvalues {shown}")


def energy_model(system: ConstrainedSystem) -> EnergyModel:
    """W = V - T0 and Q_nc of ``system`` with the spec's parameter values substituted."""
    subs = system.parameter_substitution()
    q, q_dot = system.q, system.q_dot
    parts = system.kinetic_energy_parts
    T = sum(parts, sp.Integer(0)) if parts is not None else sp.expand(
        (sp.Matrix(q_dot).T * system.M * sp.Matrix(q_dot))[0, 0] / 2)
    W = system.amended_potential
    V = (W if W is not None else 0) + (parts[2] if parts is not None else 0)
    Q_L = kinetic_forces(T, q, q_dot, system.t) - jacobian(sp.Matrix([V]), q).T
    Q_nc = (system.Q - Q_L).xreplace(subs).applyfunc(lambda e: sp.simplify(sp.expand(e)))
    W = sp.expand(W.xreplace(subs)) if W is not None else None
    D, kind, everywhere = _classify_forces(Q_nc, q, q_dot)
    B = jacobian(system.psi, q_dot).xreplace(subs) if system.u else sp.zeros(0, system.n)
    return EnergyModel(system, W, Q_nc, D, kind, everywhere, _catastatic(system, B, subs), B)


def _classify_forces(Q_nc: sp.Matrix, q: tuple, q_dot: tuple
                     ) -> tuple[sp.Matrix, str, bool]:
    n = len(q)
    zero_v = {v: 0 for v in q_dot}
    if all(e == 0 for e in Q_nc):
        return sp.zeros(n, n), NO_FORCES, True
    if any(sp.simplify(e.xreplace(zero_v)) != 0 for e in Q_nc):
        return sp.zeros(n, n), POSITION_FORCES, False
    power = sp.expand(sum(v * f for v, f in zip(q_dot, Q_nc, strict=True)))
    if sp.simplify(power) == 0:
        return sp.zeros(n, n), GYROSCOPIC, True
    R1 = jacobian(Q_nc, q_dot).xreplace(zero_v)
    D = (-(R1 + R1.T) / 2).applyfunc(sp.simplify)
    if all(e == 0 for e in D):
        return D, OTHER, False  # the power starts at degree 3 or more: no sign
    quadratic = sp.expand(-(sp.Matrix(q_dot).T * D * sp.Matrix(q_dot))[0, 0])
    higher = sp.simplify(power - quadratic)
    everywhere = False
    if higher == 0 and not (D.free_symbols & set(q)):
        eig = np.linalg.eigvalsh(np.array(D.evalf(), dtype=float))
        everywhere = bool(eig.min() >= -DISSIPATION_TOL * max(1.0, np.abs(eig).max()))
    return D, DISSIPATIVE, everywhere


def _catastatic(system: ConstrainedSystem, B: sp.Matrix, subs: dict) -> Hypothesis:
    name = "catastatic constraints (phi, psi free of t; psi linear homogeneous in q_dot)"
    t = system.t
    if any(e.has(t) for e in list(system.phi) + list(system.psi)):
        return Hypothesis(name, False, "a constraint depends on t")
    q_dot = sp.Matrix(system.q_dot)
    for k, psi in enumerate(system.psi.xreplace(subs)):
        if sp.simplify(sp.expand(psi - (B[k, :] * q_dot)[0, 0])) != 0:
            return Hypothesis(name, False, f"psi[{k}] = {sp.sstr(psi)} is not linear and "
                              "homogeneous in q_dot (not catastatic)")
    return Hypothesis(name, True, "holds" if system.m else "no constraints")
