"""Numeric functions generated from the symbolic model.

Each group of functions is generated on first use (``sympy.lambdify`` with common
subexpressions eliminated and every argument replaced by a dummy, so no user-chosen name
ever appears in generated code), so a command compiles only what it needs. Every function
takes ``(t, q, q_dot, p)``: time, coordinates (n,), velocities (n,) and the parameter
vector (k,) in the order of :attr:`CompiledModel.parameter_names`; parameters are
arguments, so ``--set`` never needs a new derivation.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np
import sympy as sp

from .model import ConstrainedSystem

#: Largest n for which implicit methods get the analytic Jacobian of Eq. (5).
ANALYTIC_JACOBIAN_MAX_N = 8


class CompiledModel:
    """Numeric evaluation of a :class:`ConstrainedSystem`.

    Parameters
    ----------
    system : ConstrainedSystem
    """

    def __init__(self, system: ConstrainedSystem):
        self.system = system
        spec = system.spec
        self.n, self.h, self.u, self.m = system.n, system.h, system.u, system.m
        self.parameter_names = tuple(spec.parameters)
        self._p_symbols = tuple(spec.parameters[k] for k in self.parameter_names)
        self.p = np.array([float(spec.parameter_values[k]) for k in self.parameter_names])
        self._args = (system.t, list(system.q), list(system.q_dot), list(self._p_symbols))

    def with_parameters(self, values: dict[str, float]) -> np.ndarray:
        """The parameter vector with some values replaced."""
        p = self.p.copy()
        for k, v in values.items():
            p[self.parameter_names.index(k)] = v
        return p

    def _compile(self, exprs: list) -> Callable:
        f = sp.lambdify(self._args, exprs, modules="numpy", cse=True, dummify=True)

        def evaluate(*args):
            # NaN/Inf are detected by the callers (they never trust a solver's flags);
            # numpy's warnings would only repeat that on stderr.
            with np.errstate(all="ignore"):
                return f(*args)

        return evaluate

    # --- groups ---------------------------------------------------------------------
    @cached_property
    def dynamics(self) -> Callable:
        """``(t, q, q_dot, p) -> (M (n,n), Q (n,1), A (m,n), b (m,1))``."""
        s = self.system
        A, b = s.constraint_equation
        return self._compile([s.M, s.Q, A, b])

    @cached_property
    def term_derivatives(self) -> Callable | None:
        """``(t, q, q_dot, p) -> [dM/dq_j (n,n) for each j, dQ/dq (n,n), dQ/dq_dot (n,n),
        dA/dq_j (m,n) for each j, dA/dq_dot_j (m,n) for each j, db/dq (m,n),
        db/dq_dot (m,n)]``: derivatives of the terms of Eq. (5), from which
        :meth:`ConstrainedDynamics.acceleration_jacobian` assembles d q_ddot/d(q, q_dot)
        numerically. Unlike differentiating the symbolic acceleration, this forms no
        symbolic inverse of K = A M^-1 A^T (0/0 where K is singular, and ~100 s of sympy
        for the car axis problem); None above :data:`ANALYTIC_JACOBIAN_MAX_N`."""
        s = self.system
        if s.n > ANALYTIC_JACOBIAN_MAX_N:
            return None
        from .model import jacobian

        A, b = s.constraint_equation
        q, v = s.q, s.q_dot
        n, m = s.n, s.m
        dM = [s.M.diff(qj) for qj in q]
        dA_q = [A.diff(qj) for qj in q] if m else []
        dA_v = [A.diff(vj) for vj in v] if m else []
        db_q = jacobian(b, q) if m else sp.zeros(0, n)
        db_v = jacobian(b, v) if m else sp.zeros(0, n)
        return self._compile([*dM, jacobian(s.Q, q), jacobian(s.Q, v), *dA_q, *dA_v,
                              db_q, db_v])

    @cached_property
    def position_constraints(self) -> Callable:
        """``(t, q, q_dot, p) -> (phi (h,1), phi_q (h,n))``."""
        s = self.system
        return self._compile([s.phi, s.phi_q])

    @cached_property
    def velocity_constraints(self) -> Callable:
        """``(t, q, q_dot, p) -> (g (m,1), dg/dq_dot (m,n))`` with g = [phi_dot; psi]."""
        s = self.system
        g = sp.Matrix.vstack(s.phi_dot, s.psi) if s.m else sp.zeros(0, 1)
        J = sp.Matrix.vstack(s.phi_q, s.psi_q_dot) if s.m else sp.zeros(0, s.n)
        return self._compile([g, J])

    @cached_property
    def mass(self) -> Callable:
        """``(t, q, q_dot, p) -> M (n,n)``."""
        return self._compile([self.system.M])

    @cached_property
    def _invariant_functions(self) -> Callable | None:
        inv = self.system.spec.invariants
        if not inv:
            return None
        return self._compile([sp.Matrix(list(inv.values()))])

    @property
    def invariant_names(self) -> tuple[str, ...]:
        return tuple(self.system.spec.invariants)

    # --- evaluation helpers -----------------------------------------------------------
    def phi(self, t: float, q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi (h,) and phi_q (h, n) at (t, q)."""
        if not self.h:
            return np.zeros(0), np.zeros((0, self.n))
        value, jac = self.position_constraints(t, q, np.zeros(self.n), p)
        return _vector(value, self.h), _matrix(jac, self.h, self.n)

    def velocity_residual(self, t: float, q: np.ndarray, q_dot: np.ndarray, p: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """[phi_dot; psi] (m,) and its Jacobian with respect to q_dot (m, n)."""
        if not self.m:
            return np.zeros(0), np.zeros((0, self.n))
        value, jac = self.velocity_constraints(t, q, q_dot, p)
        return _vector(value, self.m), _matrix(jac, self.m, self.n)

    def mass_matrix(self, t: float, q: np.ndarray, p: np.ndarray) -> np.ndarray:
        (M,) = self.mass(t, q, np.zeros(self.n), p)
        return _matrix(M, self.n, self.n)

    def invariants(self, t: float, q: np.ndarray, q_dot: np.ndarray, p: np.ndarray
                   ) -> np.ndarray:
        f = self._invariant_functions
        if f is None:
            return np.zeros(0)
        (values,) = f(t, q, q_dot, p)
        return _vector(values, len(self.invariant_names))


def _vector(value, size: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(size)


def _matrix(value, rows: int, cols: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(rows, cols)
