"""`baumgarte`: Eq. (5) with the constraint equation stabilized (Baumgarte, 1972).

The holonomic rows use phi_ddot + 2 alpha phi_dot + beta^2 phi = 0, the nonholonomic rows
psi_dot + alpha psi = 0, i.e. b is replaced by b - 2 alpha phi_dot - beta^2 phi (and
b - alpha psi). Offered for comparison: its benefit over the paper's remedy is to be
measured (`cdyn workprecision`), not assumed; alpha and beta come from
`simulate.baumgarte`.
"""

from __future__ import annotations

from cdyn.engine.formulations.standard import Standard


class Baumgarte(Standard):
    name = "baumgarte"
    description = "y = [q, q_dot] with b - 2 alpha phi_dot - beta^2 phi (Baumgarte stabilization)"

    def __init__(self, dynamics, options=None):
        super().__init__(dynamics, options)
        self.alpha = float(getattr(options, "baumgarte_alpha", 1.0))
        self.beta = float(getattr(options, "baumgarte_beta", 1.0))
        model, p, h = self.model, dynamics.p, self.model.h

        def correction(t, q, q_dot):
            g, _ = model.velocity_residual(t, q, q_dot, p)  # [phi_dot; psi]
            out = -self.alpha * g
            if h:
                phi, _ = model.phi(t, q, p)
                out[:h] = -2.0 * self.alpha * g[:h] - self.beta**2 * phi
            return out

        dynamics.b_correction = correction

    def info(self):
        return {"baumgarte_alpha": self.alpha, "baumgarte_beta": self.beta}
