"""The equilibrium equations of a spec as a numeric function of (q, lam, p), for
continuation in one parameter p.

At rest (q_dot = 0) Eq. (5) gives q_ddot = 0 exactly when the impressed force is balanced
by an ideal constraint force, Q(q, 0) + A(q)^T lam = 0 with A = [phi_q; psi_q_dot] (at
q_dot = 0 the right-hand side b of A q_ddot = b vanishes for an autonomous system, and
M^(1/2) (A M^(-1/2))^+ projects Q onto the range of A^T). With phi(q) = 0 and, where
psi(q, 0) does not vanish identically, psi(q, 0) = 0 (the conditions the equilibria search
adds), the bordered system

    F(q, lam, p) = [Q(q, 0, p) + phi_q^T lam_h + psi_q_dot^T lam_u ; phi(q, p) ; psi(q, 0, p)]

has a regular Jacobian dF/d(q, lam) at a regular equilibrium. The singular full-state
Jacobian on phi = 0 is never formed. F and dF/d(q, lam, p) are derived once with sympy and
lambdified (:func:`cdyn.engine.numeric.lambdified.compile_numpy`).

The linearisation on the constraint manifold is the one of ``cdyn modes`` and the Main
Result (J_q, J_v: the Jacobians of q_ddot at q_dot = 0), lambdified with p free; on the
tangent basis T of phi_q (orthonormal, n x (n - h)) the characteristic polynomial is
lam^(2h) det(lam^2 I - lam T^T J_v T - T^T J_q T), since phi_q J_q = phi_q J_v = 0 (Eq. 5
keeps phi_ddot = b, which vanishes with its derivatives at rest).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import sympy as sp

from cdyn.engine.errors import UsageError
from cdyn.engine.model.system import ConstrainedSystem, jacobian
from cdyn.engine.numeric.lambdified import compile_numpy

#: A singular value of phi_q below this (relative to its largest, at least 1) is rank loss.
RANK_TOL = 1e-10


class ContinuationModel:
    """F, its Jacobian and the linearisation of a spec, as functions of (q, lam) and p.

    Parameters
    ----------
    spec : Spec
    parameter : str
        The name of the continuation parameter (a spec parameter, not structural).

    Attributes
    ----------
    n, h, u : int
        Coordinates, holonomic and nonholonomic constraints.
    N : int
        Unknowns besides p: n + h + u (q, then the multipliers).
    E : int
        Equations: n + h + the psi(q, 0) rows that do not vanish identically.
    names : tuple of str
        Coordinate names.
    """

    def __init__(self, spec, parameter: str, second: str | None = None):
        for name in (parameter, second):
            if name is not None and name not in spec.parameters:
                raise UsageError(f"--param: '{name}' is not a parameter of the spec "
                                 f"(parameters: {', '.join(spec.parameters) or 'none'})")
        if parameter not in spec.parameters:
            raise UsageError(f"--param: '{parameter}' is not a parameter of the spec "
                             f"(parameters: {', '.join(spec.parameters) or 'none'})")
        self.spec = spec
        system = ConstrainedSystem(spec)
        if second == parameter:
            raise UsageError("--param2: give another parameter than --param")
        if parameter in system.structural or second in system.structural:
            raise UsageError(f"--param: '{parameter}' is structural (an exponent or a "
                             "family size): each value is its own model, not a "
                             "continuation parameter")
        if not system.is_autonomous:
            raise UsageError("continue: the system depends on t explicitly; equilibria "
                             "need an autonomous system")
        dependent = _dependents(spec, parameter) + (_dependents(spec, second) if second
                                                      else [])
        if dependent:
            raise UsageError(f"--param: the parameters {', '.join(dependent)} are defined "
                             f"from '{parameter}' (their values would stay fixed along the "
                             f"branch); set them with --set or continue in another "
                             "parameter")
        self.system = system
        self.parameter = parameter
        p = spec.parameters[parameter]
        self.p_symbol = p
        #: The second parameter (``--param2``), kept free too: every function takes its
        #: value last (:attr:`p2`, the spec's value until set).
        self.second = second
        p2 = (spec.parameters[second],) if second else ()
        self.p2 = (float(spec.parameter_values[second]),) if second else ()
        subs = {k: v for k, v in spec.parameter_substitution().items()
                if k != p and k not in p2}
        q, q_dot = tuple(system.q), tuple(system.q_dot)
        zero_v = {v: 0 for v in q_dot}
        self.n, self.h, self.u = system.n, system.h, system.u
        self.names = tuple(str(s) for s in q)
        lam = sp.symbols(f"cdyn_lam0:{system.h + system.u}") if system.m else ()
        Q0 = system.Q.xreplace(zero_v).xreplace(subs)
        phi = system.phi.xreplace(subs)
        phi_q = jacobian(phi, q) if system.h else sp.zeros(0, system.n)
        psi_qd = (jacobian(system.psi, q_dot).xreplace(zero_v).xreplace(subs)
                  if system.u else sp.zeros(0, system.n))
        A0 = sp.Matrix.vstack(phi_q, psi_qd) if system.m else sp.zeros(0, system.n)
        balance = Q0 + (A0.T * sp.Matrix(lam) if system.m else sp.zeros(system.n, 1))
        psi0 = [sp.simplify(e.xreplace(zero_v).xreplace(subs)) for e in system.psi]
        rows = list(balance) + list(phi) + [e for e in psi0 if e != 0]
        self.N = system.n + system.m
        self.E = len(rows)
        y = q + tuple(lam) + (p,)
        F = sp.Matrix(rows)
        self._F = compile_numpy(y + p2, list(F))
        self._J = compile_numpy(y + p2, F.jacobian(y).tolist())
        self._F2 = compile_numpy(y + p2, F.jacobian(p2).tolist()) if second else None
        self._A0 = compile_numpy(q + (p,) + p2, A0.tolist()) if system.m else None
        # The linearisation (the one of cdyn modes and the Main Result), p kept free.
        acc = sp.Matrix([e.xreplace(subs) for e in system.acceleration])
        acc0 = acc.xreplace(zero_v)
        self._Jq = compile_numpy(q + (p,) + p2, jacobian(acc0, q).tolist())
        self._Jv = compile_numpy(q + (p,) + p2, jacobian(acc, q_dot).xreplace(zero_v)
                                 .tolist())
        # The symmetric part of -dQ/dq_dot at rest: zero for an undamped system (flutter),
        # nonzero for a damped one (Hopf).
        dQ = -jacobian(system.Q, q_dot).xreplace(zero_v).xreplace(subs)
        self._D = compile_numpy(q + (p,) + p2, ((dQ + dQ.T) / 2).tolist())
        self._hessian = self._amended_hessian(system, subs, q, lam, (p,) + p2)

    def _amended_hessian(self, system, subs, q, lam, params):
        """d2(W - lam_h^T phi)/dq2 (W = V - T0), for the Lagrange-Dirichlet test where the
        linearisation is critical; None when the theorem's hypotheses fail."""
        from cdyn.engine.analysis.energy_forces import NO_FORCES, energy_model

        W = system.amended_potential
        if W is None or system.u:
            return None
        energy = energy_model(system)
        if not (energy.catastatic.met and energy.potential_hypothesis().met
                and energy.forces_hypothesis((NO_FORCES,)).met):
            return None
        L = W.xreplace(subs) - sum((lam[i] * system.phi[i].xreplace(subs)
                                    for i in range(system.h)), sp.Integer(0))
        H = sp.hessian(L, q)
        return compile_numpy(q + tuple(lam) + params, H.tolist())

    # --- evaluations ---------------------------------------------------------------------
    def F(self, y: np.ndarray) -> np.ndarray:
        """F at y = (q, lam, p), shape (E,)."""
        return np.asarray(self._F(*y, *self.p2), dtype=float).reshape(self.E)

    def J(self, y: np.ndarray) -> np.ndarray:
        """dF/dy at y, shape (E, N + 1)."""
        return np.asarray(self._J(*y, *self.p2), dtype=float).reshape(self.E, self.N + 1)

    def dF_dp2(self, y: np.ndarray) -> np.ndarray:
        """dF/dp2 at y, shape (E,) (``second`` given)."""
        return np.asarray(self._F2(*y, *self.p2), dtype=float).reshape(self.E)

    def _qp(self, y: np.ndarray) -> tuple:
        return tuple(y[:self.n]) + (y[-1],) + self.p2

    def tangent_basis(self, y: np.ndarray) -> np.ndarray:
        """An orthonormal basis (n, n - rank) of the null space of phi_q at y."""
        if not self.h:
            return np.eye(self.n)
        phi_q = np.asarray(self._A0(*self._qp(y)), dtype=float).reshape(-1, self.n)[:self.h]
        _, s, vh = np.linalg.svd(phi_q)
        rank = int(np.sum(s > RANK_TOL * max(s[0] if len(s) else 0.0, 1.0)))
        return vh[rank:].T

    def linearisation(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, C, T): T^T J_q T and T^T J_v T on the tangent basis T of phi_q."""
        qp = self._qp(y)
        Jq = np.asarray(self._Jq(*qp), dtype=float).reshape(self.n, self.n)
        Jv = np.asarray(self._Jv(*qp), dtype=float).reshape(self.n, self.n)
        T = self.tangent_basis(y)
        return T.T @ Jq @ T, T.T @ Jv @ T, T

    def eigenvalues(self, y: np.ndarray) -> np.ndarray:
        """The 2n roots of Eq. (125) at y: 2h exact zeros and the roots of the reduced
        pencil, shape (2n,) complex."""
        K, C, _ = self.linearisation(y)
        d = K.shape[0]
        companion = np.block([[np.zeros((d, d)), np.eye(d)], [K, C]])
        roots = np.linalg.eigvals(companion) if d else np.zeros(0, complex)
        return np.concatenate([np.zeros(2 * (self.n - d), complex), roots])

    def damped(self, y: np.ndarray) -> bool:
        """Whether the dissipation matrix on the tangent space is nonzero at y."""
        T = self.tangent_basis(y)
        D = np.asarray(self._D(*self._qp(y)), dtype=float).reshape(self.n, self.n)
        Dr = T.T @ D @ T
        return bool(Dr.size and np.max(np.abs(Dr)) > 1e-12 * (1 + np.max(np.abs(D))))

    def amended_hessian(self, y: np.ndarray) -> np.ndarray | None:
        """The Hessian of W - lam^T phi on the tangent space at y (None: the
        Lagrange-Dirichlet hypotheses fail)."""
        if self._hessian is None:
            return None
        H = np.asarray(self._hessian(*y[:self.n + self.h], y[-1], *self.p2),
                       dtype=float).reshape(self.n, self.n)
        T = self.tangent_basis(y)
        return T.T @ H @ T

    def at_value(self, value: float, name: str | None = None):
        """The spec with the continuation parameter (or ``name``) set to ``value`` (the
        exact decimal of the float's shortest repr)."""
        values = dict(self.spec.parameter_values)
        values[name or self.parameter] = sp.Rational(repr(float(value)))
        return replace(self.spec, parameter_values=values)


def _dependents(spec, parameter: str) -> list[str]:
    """The parameters whose values the spec computes from ``parameter`` (``I: m*R**2/2``),
    unless ``--set`` fixed them: the spec is read again at two values of ``parameter``."""
    from cdyn.engine.spec.document import load_spec_text

    value = spec.parameter_values[parameter]
    try:
        a = load_spec_text(spec.text, spec.source, {parameter: str(value)})
        b = load_spec_text(spec.text, spec.source, {parameter: f"({value}) + 1"})
    except Exception:  # noqa: BLE001 - the text alone may not load (a family template)
        return []
    out = []
    for name, v in a.parameter_values.items():
        if name == parameter or b.parameter_values.get(name) == v:
            continue
        if spec.parameter_values.get(name) == v:  # not fixed by --set
            out.append(name)
    return out
