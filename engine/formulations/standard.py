"""`standard`: integrate y = [q, q_dot] with Eq. (5) (the paper's Fig. 2a/2b)."""

from __future__ import annotations

import numpy as np

from cdyn.engine.formulations.base import Formulation


class Standard(Formulation):
    name = "standard"
    description = "y = [q, q_dot] integrated with Eq. (5); constraints are not enforced"
    full_state = True

    def initial(self, t0, q0, q_dot0, work=0.0):
        return self._with_work([q0, q_dot0], work)

    def rhs(self, t, y):
        n = self.n
        q, q_dot = y[:n], y[n:2 * n]
        acc = self.dynamics.acceleration(t, q, q_dot)
        return np.concatenate([q_dot, acc.q_ddot, self._work_rate(t, q, q_dot, acc)])

    def state(self, t, y):
        return y[: self.n], y[self.n:2 * self.n]

    @property
    def has_jacobian(self):
        # Baumgarte changes b, so the derivatives of the plain terms do not apply.
        return self.dynamics.b_correction is None and self.model.has_term_derivatives

    def jacobian(self, t, y):
        """[[0, I], [d q_ddot/d q, d q_ddot/d q_dot]] from the derivatives of M, Q, A, b
        (ConstrainedDynamics.acceleration_jacobian); None where it is not finite (the
        driver then uses finite differences at that state).

        With the work state W (last row and column): its column is exactly zero (W feeds
        nothing back), and its row is left zero too. That is no loss: with a zero row the
        Newton iteration of an implicit method solves W's (linear, uncoupled) stage
        equations exactly given the other stages' iterate, so W converges as they do;
        the row would only be worth its cost if W fed back."""
        if not self.has_jacobian:
            return None
        n = self.n
        blocks = self.dynamics.acceleration_jacobian(t, y[:n], y[n:2 * n])
        if blocks is None:
            return None
        J = np.zeros((2 * n + self.nw, 2 * n + self.nw))
        J[:n, n:2 * n] = np.eye(n)
        J[n:2 * n, :n], J[n:2 * n, n:2 * n] = blocks
        return J
