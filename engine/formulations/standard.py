"""`standard`: integrate y = [q, q_dot] with Eq. (5) (the paper's Fig. 2a/2b)."""

from __future__ import annotations

import numpy as np

from cdyn.engine.formulations.base import Formulation


class Standard(Formulation):
    name = "standard"
    description = "y = [q, q_dot] integrated with Eq. (5); constraints are not enforced"

    def initial(self, t0, q0, q_dot0):
        return np.concatenate([q0, q_dot0])

    def rhs(self, t, y):
        n = self.n
        q, q_dot = y[:n], y[n:]
        return np.concatenate([q_dot, self.dynamics.acceleration(t, q, q_dot).q_ddot])

    def state(self, t, y):
        return y[: self.n], y[self.n:]

    @property
    def has_jacobian(self):
        # Baumgarte changes b, so the derivatives of the plain terms do not apply.
        return self.dynamics.b_correction is None and self.model.has_term_derivatives

    def jacobian(self, t, y):
        """[[0, I], [d q_ddot/d q, d q_ddot/d q_dot]] from the derivatives of M, Q, A, b
        (ConstrainedDynamics.acceleration_jacobian); None where it is not finite (the
        driver then uses finite differences at that state)."""
        if not self.has_jacobian:
            return None
        n = self.n
        blocks = self.dynamics.acceleration_jacobian(t, y[:n], y[n:])
        if blocks is None:
            return None
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n], J[n:, n:] = blocks
        return J
