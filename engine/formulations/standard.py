"""`standard`: integrate y = [q, q_dot] with Eq. (5) (the paper's Fig. 2a/2b)."""

from __future__ import annotations

import numpy as np

from .base import Formulation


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
