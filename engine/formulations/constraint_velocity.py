"""`constraint-velocity`: the paper's remedy (Fig. 2c, Eq. 129).

The velocities of m dependent coordinates are not integrated: they are taken from the
velocity-level constraints [phi_dot; psi](q, q_dot, t) = 0 at every evaluation. The state
is y = [q (n), q_dot_I (n - r)] (then the work W, when the energy balance is kept) with
r = rank of J = [phi_q; d psi/d q_dot]. For Example 1 this is exactly Eq. (129):
y = [x1, x2, x2_dot], x1_dot = x2 x2_dot + g cos t.

The dependent set D is chosen automatically from J by QR with column pivoting (largest
pivots first) and re-chosen (the integration restarts from the current state) when
sigma_min(J_D) / sigma_max(J) falls below :data:`REPARTITION_RATIO`. With
``output.include: [q_recovered]`` a run also stores the dependent positions recovered from
phi = 0 (the paper's Fig. 2d).
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.formulations.base import Formulation
from cdyn.engine.numeric.dynamics import DynamicsError

#: Re-choose the dependent coordinates when sigma_min(J_D) / sigma_max(J) falls below this:
#: solving for the dependent velocities then amplifies errors by more than 1/ratio (a
#: fresh QR-pivoted choice is typically O(1)).
REPARTITION_RATIO = 0.1
#: Newton iterations for the dependent velocities (one suffices for Pfaffian constraints).
VELOCITY_NEWTON_MAX_ITER = 20
#: Relative residual at which the dependent velocities are accepted.
VELOCITY_TOL = 1e-15


def choose_dependent(J: np.ndarray, rcond: float = 1e-10, max_rank: int | None = None
                     ) -> np.ndarray:
    """Indices of the r most independent columns of J (QR with column pivoting); r is the
    numerical rank, at most ``max_rank`` (the rank of dependent constraints found at the
    start: off the manifold their drift makes J numerically full rank)."""
    from scipy.linalg import qr  # imported on use: runs that never partition skip it

    if J.shape[0] == 0:
        return np.zeros(0, dtype=int)
    _, R, piv = qr(J, pivoting=True, mode="economic")
    d = np.abs(np.diag(R))
    r = int((d > rcond * max(d.max(initial=0.0), 1e-300)).sum())
    if max_rank is not None:
        r = min(r, max_rank)
    return np.sort(piv[:r])


class ConstraintVelocity(Formulation):
    name = "constraint-velocity"
    description = ("y = [q, q_dot_I]: dependent velocities from [phi_dot; psi] = 0 at every "
                   "evaluation (the paper's Eq. 129 / Fig. 2c)")

    def __init__(self, dynamics, options=None):
        super().__init__(dynamics, options)
        self.dependent = np.zeros(0, dtype=int)
        self.independent = np.arange(self.n)
        self.n_repartitions = 0
        self._qd_dep = np.zeros(0)

    @property
    def dependent_velocities(self) -> np.ndarray:
        """The last dependent velocities q_dot[dependent] (r,): the starting guess of the
        next Newton solve in :meth:`velocities`.

        The compiled backend hands them to C before a call (its Newton solves start from
        them too) and sets them from what C solved last, so that a run continued on
        either backend starts from the same guess. Set with an array of shape (r,)
        (stored as a copy)."""
        return self._qd_dep

    @dependent_velocities.setter
    def dependent_velocities(self, values: np.ndarray) -> None:
        self._qd_dep = np.array(values, dtype=float)

    def partition(self, t, q, q_dot):
        _, J = self.model.velocity_residual(t, q, q_dot, self.dynamics.p)
        dep = self._choose(J)
        self.dependent = dep
        self.independent = np.setdiff1d(np.arange(self.n), dep)
        self._qd_dep = q_dot[dep].copy()

    def _choose(self, J: np.ndarray) -> np.ndarray:
        cal = self.dynamics.calibration
        # Dependent constraints keep the rank found at the start (with the drift's
        # extra rank, BDF on Ex. 6B + Eq. 96 took all three velocities as dependent at
        # t ~ 2.8 and reported "ok" 0.7 off the motion).
        return choose_dependent(J, max_rank=cal.rank if cal is not None and
                                cal.kind == "redundant" else None)

    def initial(self, t0, q0, q_dot0, work=0.0):
        self.partition(t0, q0, q_dot0)
        return self._with_work([q0, q_dot0[self.independent]], work)

    def velocities(self, t, q, qd_ind):
        """Full q_dot from q and the independent velocities (Newton on the dependent ones)."""
        n, model, p = self.n, self.model, self.dynamics.p
        q_dot = np.empty(n)
        q_dot[self.independent] = qd_ind
        dep = self.dependent
        q_dot[dep] = self._qd_dep
        if not len(dep):
            return q_dot
        scale = 1.0 + np.abs(q_dot).max()
        for _ in range(VELOCITY_NEWTON_MAX_ITER):
            g, J = model.velocity_residual(t, q, q_dot, p)
            if np.abs(g).max() <= VELOCITY_TOL * scale:
                break
            step, *_ = np.linalg.lstsq(J[:, dep], g, rcond=None)
            q_dot[dep] -= step
            if not np.all(np.isfinite(q_dot)):
                raise DynamicsError(f"dependent velocities are not finite at t={t:.17g}")
            if np.abs(step).max() <= VELOCITY_TOL * scale:
                break
        self._qd_dep = q_dot[dep].copy()
        return q_dot

    def rhs(self, t, y):
        n = self.n
        q = y[:n]
        q_dot = self.velocities(t, q, y[n:n + len(self.independent)])
        acc = self.dynamics.acceleration(t, q, q_dot)
        return np.concatenate([q_dot, acc.q_ddot[self.independent],
                               self._work_rate(t, q, q_dot, acc)])

    def state(self, t, y):
        q = y[: self.n]
        return q, self.velocities(t, q, y[self.n:self.n + len(self.independent)])

    def needs_restart(self, t, y):
        if not len(self.dependent):
            return False
        q, q_dot = self.state(t, y)
        _, J = self.model.velocity_residual(t, q, q_dot, self.dynamics.p)
        if self._ratio(J) >= REPARTITION_RATIO:
            return False
        # Degraded: restart only when column pivoting would now choose another set. Where
        # the current set is still the best one (Example 6D at |z_dot| > 5, where J's
        # velocity-quadratic rows grow with z_dot) a restart changes nothing but resets the
        # integrator: BDF restarted 20,374 times and lost 4e-4.
        return not np.array_equal(self._choose(J), self.dependent)

    def degraded_but_best(self, t, q, q_dot) -> tuple[bool, float]:
        """(keep, ratio) for the compiled driver's hand-back: whether column pivoting would
        choose the current set again (re-choosing would change nothing), and its
        sigma_min(J_D) / sigma_max(J)."""
        _, J = self.model.velocity_residual(t, q, q_dot, self.dynamics.p)
        return bool(np.array_equal(self._choose(J), self.dependent)), self._ratio(J)

    def _ratio(self, J: np.ndarray) -> float:
        s_dep = np.linalg.svd(J[:, self.dependent], compute_uv=False)
        return float(s_dep.min() / max(np.linalg.norm(J, 2), 1e-300))

    def restart(self, t, q, q_dot, work=0.0):
        """Re-choose the partition; returns the new y (with the work W carried on)."""
        self.n_repartitions += 1
        return self.initial(t, q, q_dot, work)

    def info(self):
        names = self.model.coordinates
        return {"dependent_velocities": ",".join(names[i] + "_dot" for i in self.dependent),
                "n_repartitions": self.n_repartitions}
