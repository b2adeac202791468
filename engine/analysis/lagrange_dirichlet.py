"""The Lagrange-Dirichlet test at an isolated equilibrium: a strict minimum of the potential
on the constraint manifold proves stability where the Main Result may stay undecided.

It applies to a system with a potential V, no other forces and only holonomic constraints.
The Hessian of V - mu . phi (mu the multipliers, grad V = phi_q^T mu) is restricted to the
tangent space of phi = 0 at the equilibrium; positive eigenvalues mean a strict minimum.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from cdyn.engine.analysis.equilibria import EquilibriumProblem, EquilibriumSet
from cdyn.engine.analysis.verdicts import (
    CONCLUDES_STABLE,
    LAGRANGE_DIRICHLET,
    TheoremResult,
    not_applicable,
)

#: Singular values of the constraint Jacobian below this (relative to the largest, at least
#: 1) are zero: the rank that fixes the tangent space.
RANK_TOL = 1e-10
#: Restricted Hessian eigenvalues within this (relative to the largest |eigenvalue|, at
#: least 1) of zero make the test undecided.
EIGENVALUE_TOL = 1e-10


def lagrange_dirichlet(problem: EquilibriumProblem, s: EquilibriumSet) -> TheoremResult:
    """The Lagrange-Dirichlet test at ``s`` (not applicable unless ``s`` is an isolated
    equilibrium of a potential system with only holonomic constraints)."""
    system = problem.system
    spec = system.spec
    # With a kinetic energy T = T2 + T1 + T0 the potential of the test is the amended
    # V - T0 (T1's gyroscopic forces do no work); a T depending on t has no such test.
    parts = system.kinetic_energy_parts
    if parts is not None and any(p.has(system.t) for p in parts):
        return not_applicable(LAGRANGE_DIRICHLET)
    if system.amended_potential is None or system.u or s.kind != "isolated":
        return not_applicable(LAGRANGE_DIRICHLET)
    if any(f != 0 for f in spec.forces):
        return not_applicable(LAGRANGE_DIRICHLET)
    Z, hess = _restricted_hessian_parts(problem, s)
    if Z.shape[1] == 0:
        return TheoremResult(LAGRANGE_DIRICHLET, True, None,
                             "no free directions on the constraint manifold")
    eig = np.linalg.eigvalsh(Z.T @ hess @ Z)
    name = "V - T0" if parts is not None and parts[2] != 0 else "V"
    return _outcome(tuple(float(e) for e in eig), name)


def _restricted_hessian_parts(problem: EquilibriumProblem, s: EquilibriumSet
                              ) -> tuple[np.ndarray, np.ndarray]:
    """(Z, H): a basis of the tangent space of phi = 0 at the point, shape (n, n - rank),
    and the Hessian of V - mu . phi there, shape (n, n)."""
    system = problem.system
    spec = system.spec
    subs = spec.parameter_substitution()
    q = system.q
    point = dict(s.parametrization.items())
    V = system.amended_potential.xreplace(subs)
    grad = np.array([float(sp.diff(V, c).xreplace(point)) for c in q])
    hess = np.array([[float(sp.diff(V, a, b).xreplace(point)) for b in q] for a in q])
    if not system.h:
        return np.eye(len(q)), hess
    phi = [e.xreplace(subs) for e in system.phi]
    J = np.array([[float(sp.diff(f, c).xreplace(point)) for c in q] for f in phi])
    mu, *_ = np.linalg.lstsq(J.T, grad, rcond=None)
    for k, f in enumerate(phi):
        hess = hess - mu[k] * np.array([[float(sp.diff(f, a, b).xreplace(point))
                                          for b in q] for a in q])
    _, sv, vt = np.linalg.svd(J)
    rank = int((sv > RANK_TOL * max(1.0, sv.max(initial=0.0))).sum())
    return vt[rank:].T, hess


def _outcome(eig: tuple[float, ...], name: str = "V") -> TheoremResult:
    """The test's verdict from the restricted Hessian eigenvalues (ascending); ``name``
    names the potential tested (V, or the amended V - T0) in the reason."""
    scale = EIGENVALUE_TOL * max(1.0, max(abs(e) for e in eig))
    if min(eig) > scale:
        shown = ", ".join(f"{e:.6g}" for e in eig)
        return TheoremResult(LAGRANGE_DIRICHLET, True, CONCLUDES_STABLE,
                             f"{name} has a strict minimum on the constraint manifold (restricted "
                             f"Hessian eigenvalues {shown}): stable", eig)
    if min(eig) < -scale:
        return TheoremResult(LAGRANGE_DIRICHLET, True, None,
                             f"not a minimum of {name} on the constraint manifold (restricted "
                             f"Hessian eigenvalue {min(eig):.6g} < 0); the theorem gives no "
                             "stability", eig)
    return TheoremResult(LAGRANGE_DIRICHLET, True, None,
                         "restricted Hessian is singular; the test is inconclusive", eig)
