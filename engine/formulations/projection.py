"""`projection`: after every accepted step, project q onto phi = 0 and then q_dot onto
phi_dot = 0, psi = 0, each in the M-weighted norm (as DifferentialEquations.jl's
ManifoldProjection callback does). Between steps the state is that of `standard`.

On the Python backend :meth:`Projection.after_step` does it; on the compiled backend the C
drivers do it themselves (``compiled/csrc/uk_project.c``, no Python per step: the steps'
ends and the interpolated samples are projected there, and the counts are handed back
through :meth:`Projection.add_counts`). It is what `simulate.formulation: auto` chooses for
a constrained system (:mod:`cdyn.engine.formulations.choice`)."""

from __future__ import annotations

from cdyn.engine.formulations.standard import Standard
from cdyn.engine.numeric.initial import project


class Projection(Standard):
    name = "projection"
    description = ("y = [q, q_dot]; after each accepted step q is projected onto phi = 0 and "
                   "q_dot onto [phi_dot; psi] = 0 (M-weighted nearest point)")
    modifies_state = True

    def __init__(self, dynamics, options=None):
        super().__init__(dynamics, options)
        self.n_projections = 0
        self.n_failed = 0

    def after_step(self, t, y):
        n, model, p = self.n, self.model, self.dynamics.p
        q, q_dot = y[:n].copy(), y[n:2 * n].copy()
        M = model.mass_matrix(t, q, p)
        ok_q = ok_v = True
        if model.h:
            q, ok_q = project(lambda x: model.phi(t, x, p), q, M)
            M = model.mass_matrix(t, q, p)
        if model.m:
            q_dot, ok_v = project(lambda v: model.velocity_residual(t, q, v, p), q_dot, M)
        self.n_projections += 1
        self.n_failed += not (ok_q and ok_v)
        y = y.copy()
        y[:n], y[n:2 * n] = q, q_dot  # the work W (if kept) is not projected
        return y

    def add_counts(self, n_projections: int, n_failed: int) -> None:
        """Projections done (and not converged) elsewhere: by the compiled driver."""
        self.n_projections += n_projections
        self.n_failed += n_failed

    def info(self):
        return {"drift_control": "projection", "n_projections": self.n_projections,
                "n_failed_projections": self.n_failed}
