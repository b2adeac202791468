"""The symbolic constrained system: M, Q, phi, psi, and the constraint equation A q_ddot = b.

Notation follows the paper (Udwadia & Bulatovic) and ``sympy.physics.mechanics``:
``q``, ``q_dot`` (n), ``M`` (n x n), ``Q`` (n), ``phi`` (h holonomic), ``psi`` (u
nonholonomic), ``A`` (m x n) and ``b`` (m) with m = h + u, from differentiating each phi
twice and each psi once (Eq. 4).

The explicit acceleration of Eq. (5),

    q_ddot = a + M^{-1} A^T (A M^{-1} A^T)^+ (b - A a),   a = M^{-1} Q,

(equal to ``a + M^{-1/2} (A M^{-1/2})^+ (b - A a)``) is available symbolically for
display and tests (:attr:`ConstrainedSystem.acceleration`). The run-time path evaluates
M, Q, A, b numerically and solves; it never depends on symbolic simplification.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from cdyn.engine.model.lagrangian import (
    dissipative_forces,
    kinetic_forces,
    mass_from_kinetic_energy,
)
from cdyn.engine.spec.document import Spec
from cdyn.engine.spec.lagrangian_section import velocity_degree_parts


def jacobian(exprs: sp.Matrix, variables: tuple[sp.Symbol, ...]) -> sp.Matrix:
    """d exprs / d variables, differentiating each entry only by the symbols it contains.

    Parameters
    ----------
    exprs : sympy.Matrix, shape (k, 1)
    variables : tuple of sympy.Symbol, length n

    Returns
    -------
    sympy.Matrix, shape (k, n)
    """
    index = {v: j for j, v in enumerate(variables)}
    J = sp.zeros(len(exprs), len(variables))
    for i, e in enumerate(exprs):
        for s in e.free_symbols:
            j = index.get(s)
            if j is not None:
                J[i, j] = sp.diff(e, s)
    return J


class ConstrainedSystem:
    """The constrained mechanical system of one spec, as sympy objects.

    Parameters
    ----------
    spec : Spec

    Attributes
    ----------
    M : sympy.Matrix, shape (n, n)
        As given under `mass`, or d2T/dq_dot2 from `kinetic_energy`.
    Q : sympy.Matrix, shape (n, 1)
        Impressed forces including the potential's -dV/dq, the velocity forces of a
        kinetic energy (:func:`~cdyn.engine.model.lagrangian.kinetic_forces`) and a
        dissipation's -dD/dq_dot.
    phi : sympy.Matrix, shape (h, 1)
        Holonomic constraints phi(q, t).
    psi : sympy.Matrix, shape (u, 1)
        Nonholonomic constraints psi(q, q_dot, t).
    h, u, m : int
        Numbers of holonomic, nonholonomic and all constraints (m = h + u).
    structural : tuple of str
        Parameters whose values were substituted before the derivation (see
        :func:`_structural_parameters`).

    Notes
    -----
    Parameters other than the structural ones stay symbolic (so ``--set`` does not need a
    new derivation); :meth:`parameter_substitution` maps them to the spec's values.
    """

    def __init__(self, spec: Spec):
        self.spec = spec
        self.q = spec.q
        self.q_dot = spec.q_dot
        self.t = spec.t
        self.n = spec.n
        pieces = [spec.forces, sp.Matrix([spec.potential or 0]),
                  sp.Matrix([spec.kinetic_energy or 0]), sp.Matrix([spec.dissipation or 0]),
                  sp.Matrix(list(spec.holonomic) or [0]), sp.Matrix(list(spec.nonholonomic) or [0])]
        if spec.mass is not None:
            pieces.append(spec.mass)
        self.structural = _structural_parameters(spec, pieces)
        subs = {spec.parameters[k]: spec.parameter_values[k] for k in self.structural}

        def fix_structural(e):
            return e.xreplace(subs) if subs else e

        self._fix_structural = fix_structural
        Q = fix_structural(sp.Matrix(spec.forces))
        if spec.kinetic_energy is not None:
            T = fix_structural(spec.kinetic_energy)
            self.M = mass_from_kinetic_energy(T, self.q_dot)
            Q = Q + kinetic_forces(T, self.q, self.q_dot, self.t)
        else:
            self.M = fix_structural(spec.mass)
        if spec.potential is not None:
            Q = Q - jacobian(sp.Matrix([fix_structural(spec.potential)]), self.q).T
        if spec.dissipation is not None:
            Q = Q + dissipative_forces(fix_structural(spec.dissipation), self.q_dot)
        self.Q = Q
        self.phi = sp.Matrix(len(spec.holonomic), 1,
                             [fix_structural(e) for e in spec.holonomic])
        self.psi = sp.Matrix(len(spec.nonholonomic), 1,
                             [fix_structural(e) for e in spec.nonholonomic])
        self.h = len(spec.holonomic)
        self.u = len(spec.nonholonomic)
        self.m = self.h + self.u

    # --- energies ----------------------------------------------------------------------
    @cached_property
    def kinetic_energy_parts(self) -> tuple[sp.Expr, sp.Expr, sp.Expr] | None:
        """(T2, T1, T0): the parts of the spec's `kinetic_energy` of degree 2, 1 and 0 in
        q_dot (structural parameters substituted); None when the spec gives `mass`."""
        if self.spec.kinetic_energy is None:
            return None
        return velocity_degree_parts(self._fix_structural(self.spec.kinetic_energy),
                                     self.q_dot)

    @cached_property
    def amended_potential(self) -> sp.Expr | None:
        """V - T0, the potential whose stationary points are the equilibria of a system
        with a kinetic energy T = T2 + T1 + T0 (T0 of a rotating frame); V alone without
        T0; None when there is neither a potential nor a T0."""
        V = self.spec.potential
        V = self._fix_structural(V) if V is not None else None
        parts = self.kinetic_energy_parts
        T0 = parts[2] if parts is not None else sp.Integer(0)
        if T0 == 0:
            return V
        return (V if V is not None else sp.Integer(0)) - T0

    # --- the energy balance ------------------------------------------------------------
    @cached_property
    def energy(self) -> sp.Expr | None:
        """E = q_dot^T M q_dot / 2 + V (T2 + V for a `kinetic_energy`), or None when the
        spec has neither a `potential` nor a `kinetic_energy` (no balance is kept)."""
        if self.spec.potential is None and self.spec.kinetic_energy is None:
            return None
        qd = sp.Matrix(self.q_dot)
        V = self._fix_structural(self.spec.potential) if self.spec.potential is not None \
            else sp.Integer(0)
        return sp.expand((qd.T * self.M * qd)[0, 0] / 2) + V

    @cached_property
    def work_rate_terms(self) -> sp.Expr | None:
        """w0 = dE/dq . q_dot + dE/dt, the part of dW/dt that needs no acceleration.

        Along the motion M q_ddot = Q + Q^c with Q = -dV/dq + Q', so the power of the
        forces other than -dV/dq (impressed Q', the velocity forces of a T, constraint
        force Q^c) plus the explicit rates is

            dW/dt = q_dot^T (Q' + Q^c) + q_dot^T M_dot q_dot / 2 + dV/dt
                  = w0 + (M q_dot) . q_ddot                     (= dE/dt),

        with M_dot = sum_k dM/dq_k q_dot_k + dM/dt. Evaluated this way Q^c and the
        multipliers are never formed: the integrator's own q_ddot carries them. None
        when :attr:`energy` is None."""
        E = self.energy
        if E is None:
            return None
        rate = sum((sp.diff(E, qk) * vk for qk, vk in zip(self.q, self.q_dot, strict=True)),
                   sp.Integer(0)) + sp.diff(E, self.t)
        # A sign or Heaviside in M or V differentiates to a DiracDelta, which no numeric
        # evaluation takes: its value off the jump (0) is the pointwise rate.
        rate = rate.replace(sp.DiracDelta, lambda *args: sp.Integer(0)).replace(
            lambda e: isinstance(e, sp.Derivative) and e.expr.func in (sp.sign, sp.Heaviside),
            lambda e: sp.Integer(0))
        return sp.expand(rate)

    @cached_property
    def monitored_invariants(self) -> dict[str, sp.Expr]:
        """The invariants whose drift a run records: the spec's (the ``energy`` cdyn adds
        is among them only where it is conserved; a damped or driven energy is the run's
        ``energy`` dataset and balance instead)."""
        return dict(self.spec.invariants)

    # --- constraint kinematics ----------------------------------------------------------
    @cached_property
    def phi_q(self) -> sp.Matrix:
        """d phi / d q, shape (h, n)."""
        return jacobian(self.phi, self.q) if self.h else sp.zeros(0, self.n)

    @cached_property
    def phi_t(self) -> sp.Matrix:
        """d phi / d t, shape (h, 1)."""
        return self.phi.diff(self.t) if self.h else sp.zeros(0, 1)

    @cached_property
    def phi_dot(self) -> sp.Matrix:
        """d phi / dt = phi_q q_dot + phi_t, shape (h, 1)."""
        if not self.h:
            return sp.zeros(0, 1)
        return self.phi_q * sp.Matrix(self.q_dot) + self.phi_t

    @cached_property
    def psi_q_dot(self) -> sp.Matrix:
        """d psi / d q_dot, shape (u, n)."""
        return jacobian(self.psi, self.q_dot) if self.u else sp.zeros(0, self.n)

    @cached_property
    def constraint_equation(self) -> tuple[sp.Matrix, sp.Matrix]:
        """(A, b) of Eq. (4): A q_ddot = b, from phi_ddot = 0 and psi_dot = 0.

        Returns
        -------
        A : sympy.Matrix, shape (m, n)
        b : sympy.Matrix, shape (m, 1)
        """
        qd = sp.Matrix(self.q_dot)
        rows_A, rows_b = [], []
        if self.h:
            # phi_ddot = phi_q q_ddot + (d phi_dot/d q) q_dot + d phi_dot/d t.
            dq = jacobian(self.phi_dot, self.q)
            rows_A.append(self.phi_q)
            rows_b.append(-(dq * qd + self.phi_dot.diff(self.t)))
        if self.u:
            # psi_dot = psi_q_dot q_ddot + psi_q q_dot + psi_t.
            psi_q = jacobian(self.psi, self.q)
            rows_A.append(self.psi_q_dot)
            rows_b.append(-(psi_q * qd + self.psi.diff(self.t)))
        if not rows_A:
            return sp.zeros(0, self.n), sp.zeros(0, 1)
        A = sp.Matrix.vstack(*rows_A)
        b = sp.Matrix.vstack(*rows_b).applyfunc(sp.expand)
        return A, b

    @cached_property
    def term_derivatives(self) -> list[sp.Matrix]:
        """The derivatives of Eq. (5)'s terms that its analytic Jacobian is assembled from
        (:meth:`cdyn.engine.numeric.dynamics.ConstrainedDynamics.acceleration_jacobian`),
        in this order:
        dM/dq_j (n, n) for each j, dQ/dq (n, n), dQ/dq_dot (n, n), then when m > 0
        dA/dq_j (m, n) for each j and dA/dq_dot_j (m, n) for each j, and last db/dq (m, n),
        db/dq_dot (m, n). Both the lambdified and the C evaluation are generated from this
        one list (:mod:`cdyn.engine.numeric.lambdified`, :mod:`cdyn.engine.compiled.codegen`).
        """
        A, b = self.constraint_equation
        q, v, n, m = self.q, self.q_dot, self.n, self.m
        dM = [self.M.diff(qj) for qj in q]
        dA_q = [A.diff(qj) for qj in q] if m else []
        dA_v = [A.diff(vj) for vj in v] if m else []
        db_q = jacobian(b, q) if m else sp.zeros(0, n)
        db_v = jacobian(b, v) if m else sp.zeros(0, n)
        return [*dM, jacobian(self.Q, q), jacobian(self.Q, v), *dA_q, *dA_v, db_q, db_v]

    @cached_property
    def has_pointwise_term_derivatives(self) -> bool:
        """Whether :attr:`term_derivatives` has a value at every state: False when one is a
        distribution (``DiracDelta``, from ``sign`` or ``Heaviside`` in Q, M, phi or psi),
        which no numeric evaluation can take (the Jacobian then comes from finite
        differences)."""
        return not any(d.has(sp.DiracDelta) for d in self.term_derivatives)

    @property
    def A(self) -> sp.Matrix:
        """A of A q_ddot = b, shape (m, n)."""
        return self.constraint_equation[0]

    @property
    def b(self) -> sp.Matrix:
        """b of A q_ddot = b, shape (m, 1)."""
        return self.constraint_equation[1]

    # --- classification -------------------------------------------------------------
    @cached_property
    def is_autonomous(self) -> bool:
        """True when t appears nowhere in M, Q, phi or psi."""
        pieces = [self.M, self.Q, self.phi, self.psi]
        return not any(self.t in piece.free_symbols for piece in pieces)

    @cached_property
    def is_identity_mass(self) -> bool:
        """True when M is the identity (whatever the spec's `mass` spelled)."""
        return self.M == sp.eye(self.n)

    def parameter_substitution(self) -> dict[sp.Symbol, sp.Expr]:
        """Map each parameter symbol to the spec's (exact) value."""
        return self.spec.parameter_substitution()

    # --- the explicit equation (symbolic; for display, tests and small systems) ----------
    @cached_property
    def _M_inv(self) -> sp.Matrix:
        """M^{-1}, shape (n, n) (directly when M is the identity or diagonal)."""
        if self.is_identity_mass:
            return sp.eye(self.n)
        if self.M.is_diagonal():
            return sp.diag(*[1 / self.M[i, i] for i in range(self.n)])
        return self.M.inv()

    @cached_property
    def unconstrained_acceleration(self) -> sp.Matrix:
        """a = M^{-1} Q, shape (n, 1)."""
        return self._M_inv * self.Q

    @cached_property
    def _gram_inverse(self) -> tuple[sp.Matrix, sp.Matrix, bool]:
        """(K^{-1} or K^+, b - A a, full_rank) with the Gram matrix K = A M^{-1} A^T,
        shapes (m, m) and (m, 1): K^{-1} when det K is not identically 0, else the
        Moore-Penrose inverse."""
        A, b = self.constraint_equation
        a = self.unconstrained_acceleration
        K = (A * self._M_inv * A.T).applyfunc(sp.cancel)
        residual = (b - A * a).applyfunc(sp.expand)
        det = sp.cancel(K.det()) if K.shape[0] else sp.Integer(1)
        if det != 0:
            return _inverse(K, det), residual, True
        # Redundant (dependent) constraints: the Moore-Penrose inverse of the Gram matrix.
        return K.pinv().applyfunc(sp.cancel), residual, False

    @cached_property
    def multipliers(self) -> sp.Matrix:
        """Minimum-norm Lagrange multipliers lambda (Eq. 9 with w = 0; Eq. 10 when
        rank A = m), shape (m, 1)."""
        if not self.m:
            return sp.zeros(0, 1)
        K_plus, residual, _ = self._gram_inverse
        return (K_plus * residual).applyfunc(sp.cancel)

    @cached_property
    def constraint_force(self) -> sp.Matrix:
        """Q^c = A^T (A M^{-1} A^T)^+ (b - A a), shape (n, 1)."""
        if not self.m:
            return sp.zeros(self.n, 1)
        return (self.A.T * self.multipliers).applyfunc(sp.cancel)

    @cached_property
    def acceleration(self) -> sp.Matrix:
        """The explicit acceleration q_ddot of Eq. (5), shape (n, 1), in rational normal form
        per entry (``sympy.cancel``); not simplified further."""
        a = self.unconstrained_acceleration
        if not self.m:
            return a.applyfunc(sp.cancel)
        return (a + self._M_inv * self.constraint_force).applyfunc(sp.cancel)

    @cached_property
    def has_redundant_constraints(self) -> bool:
        """Whether A M^{-1} A^T is singular identically (dependent constraints)."""
        return self.m > 0 and not self._gram_inverse[2]

    def numeric_rank(self, values: dict[sp.Symbol, float], tol: float = 1e-10) -> int:
        """Rank of A at a numeric state (a dict of every symbol of A to a float): the
        singular values above ``tol`` times max(1, the largest)."""
        if not self.m:
            return 0
        A_values = np.array(self.A.subs(values).evalf(), dtype=float)
        s = np.linalg.svd(A_values, compute_uv=False)
        return int((s > tol * max(1.0, s.max(initial=0.0))).sum())


def _structural_parameters(spec: Spec, pieces) -> tuple[str, ...]:
    """Parameters that appear in an exponent (``x1**p``), and those that size indexed
    families (:attr:`Spec.index_parameters`, the ``N`` of ``1..N``).

    Their values are substituted before differentiation: d(x**p)/dx = p*x**p/x is 0/0 at
    x = 0 when p stays symbolic, while x**7 differentiates to 7*x**6; and the family
    expansion has already written N's value into the entries (N = 4 is a model with more
    coordinates and constraints than N = 3, not the same model at another parameter
    value). Each value of a structural parameter is therefore its own model and its own
    compiled library. They are recorded so that results say which parameters were fixed
    in the derivation.
    """
    by_symbol = {v: k for k, v in spec.parameters.items()}
    found: set[str] = set(spec.index_parameters)
    for piece in pieces:
        for power in piece.atoms(sp.Pow):
            for symbol in power.exp.free_symbols:
                if symbol in by_symbol:
                    found.add(by_symbol[symbol])
    return tuple(k for k in spec.parameters if k in found)


def _inverse(K: sp.Matrix, det: sp.Expr) -> sp.Matrix:
    """K^{-1} from its adjugate and (nonzero) determinant ``det``, entries cancelled."""
    if K.shape == (1, 1):
        return sp.Matrix([[1 / K[0, 0]]])
    return (K.adjugate() / det).applyfunc(sp.cancel)
