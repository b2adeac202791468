"""The numeric interface of a model: sizes, names, the parameter vector and evaluations.

Every run-time consumer (initial data, the formulations, Eq. (5)'s solve, the compiled
backend, post-processing) reads a model through this interface only. Three classes provide
it: :class:`~cdyn.engine.numeric.lambdified.LambdifiedModel` generates its functions from the
sympy model (``lambdify``), :class:`~cdyn.engine.compiled.library_model.LibraryModel` takes them
from a compiled library, and :class:`~cdyn.engine.run.warm.WarmModel` from a cached one
with no sympy at all. Each evaluation takes ``(t, q, q_dot, p)``: time,
coordinates (n,), velocities (n,) and the parameter vector (k,) in the order of
:attr:`parameter_names`.
"""

from __future__ import annotations

import numpy as np


class NumericModel:
    """Base of the numeric models (see the module docstring).

    Attributes
    ----------
    n, h, u, m : int
        Coordinates, holonomic and nonholonomic constraints, m = h + u.
    coordinates : tuple of str, length n
    is_identity_mass : bool
    parameter_names : tuple of str
    p : ndarray, shape (k,)
        The parameter values of the spec (after ``--set``).
    invariant_names : tuple of str
    has_energy : bool
        Whether the spec has a `potential` or a `kinetic_energy`: then E = q_dot^T M q_dot
        / 2 + V is evaluated (``energy``) and the run integrates its work W as one more
        state (the energy balance E - E(0) - W).
    has_term_derivatives : bool
        Whether ``term_derivatives`` (the derivatives of M, Q, A, b that the analytic
        Jacobian of Eq. (5) is assembled from) exists; known without generating them (a
        DOP853 run never evaluates them).

    Subclasses provide ``position_constraints``, ``velocity_constraints``, ``mass``,
    ``_invariant_functions`` and ``_energy_function`` (see
    :class:`~cdyn.engine.numeric.lambdified.LambdifiedModel`).
    """

    has_energy: bool = False

    n: int
    h: int
    u: int
    m: int
    coordinates: tuple[str, ...]
    is_identity_mass: bool
    parameter_names: tuple[str, ...]
    p: np.ndarray
    has_term_derivatives: bool

    def with_parameters(self, values: dict[str, float]) -> np.ndarray:
        """The parameter vector with some values replaced."""
        p = self.p.copy()
        for k, v in values.items():
            p[self.parameter_names.index(k)] = v
        return p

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
        """M (n, n) at (t, q)."""
        (M,) = self.mass(t, q, np.zeros(self.n), p)
        return _matrix(M, self.n, self.n)

    def invariants(self, t: float, q: np.ndarray, q_dot: np.ndarray, p: np.ndarray
                   ) -> np.ndarray:
        """The spec's invariants (len(invariant_names),) at one state."""
        f = self._invariant_functions
        if f is None:
            return np.zeros(0)
        (values,) = f(t, q, q_dot, p)
        return _vector(values, len(self.invariant_names))

    def invariant_gradient(self, t: float, q: np.ndarray, q_dot: np.ndarray,
                           p: np.ndarray) -> np.ndarray | None:
        """dI_k/dy (len(invariant_names), 2n) at one state, y = (q, q_dot), where the
        model has it exactly (a templated family's summands differentiated once), else
        None: the relative metrics' scales then take forward differences
        (:mod:`cdyn.engine.run.relative_scales`)."""
        return None

    def energy(self, t: float, q: np.ndarray, q_dot: np.ndarray, p: np.ndarray
               ) -> tuple[float, float]:
        """(E, w0) at one state: E = q_dot^T M q_dot / 2 + V and w0 = dE/dq . q_dot +
        dE/dt, so that the work rate is dW/dt = w0 + (M q_dot) . q_ddot (see
        :attr:`cdyn.engine.model.system.ConstrainedSystem.work_rate_terms`). Only when
        :attr:`has_energy`."""
        E, w0 = self._energy_function(t, q, q_dot, p)
        return float(E), float(w0)

    def energy_samples(self, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray,
                       p: np.ndarray) -> np.ndarray:
        """E at N samples, shape (N,) (t (N,), q and q_dot (N, n))."""
        return np.array([self.energy(t[i], q[i], q_dot[i], p)[0] for i in range(len(t))],
                        dtype=float).reshape(len(t))


def _vector(value, size: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(size)


def _matrix(value, rows: int, cols: int) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(rows, cols)
