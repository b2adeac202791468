"""A formulation with forward sensitivities integrated beside its state.

The integrator's state is [y, S / sigma]: y the inner formulation's (``standard``,
``baumgarte`` or ``projection``: y = [q, q_dot] and the work W), then the sensitivity
matrix S (2n, k) = d[q; q_dot]/d(targets), column by column. Its rate is the forward
sensitivity equation of y' = F(y; p)::

    S_q' = S_q_dot,      S_q_dot' = (d q_ddot/d q) S_q + (d q_ddot/d q_dot) S_q_dot
                                    + d q_ddot/d p

with the derivatives of :class:`cdyn.engine.numeric.sensitivity.SensitivityTerms`.
S is in the integrator's error control (sigma = 1) unless the run leaves it out: sigma
is then :data:`OUT_OF_ERROR_CONTROL_SCALE`, which makes S's share of the error norm
negligible (as the work W is scaled, cdyn.engine.formulations.base).

Under ``projection`` S follows the derivative of the projection, taken at the projected
state: S_q onto the linearised constraint phi_q S_q + phi_p = 0 and then S_q_dot onto
g_q S_q + g_q_dot S_q_dot + g_p = 0 (g = [phi_dot; psi]), each the M-weighted
nearest-point projection (the derivative of the M-weighted nearest-point map at a point
of the manifold).
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.formulations.base import Formulation

#: sigma of a run that leaves S out of the error control: S / sigma is ~1e-100 of S, so
#: its error estimate is negligible against atol (and far from underflow).
OUT_OF_ERROR_CONTROL_SCALE = 1e100


class WithSensitivities(Formulation):
    """``inner`` with the sensitivities of ``terms``' targets (see the module).

    Parameters
    ----------
    inner : Formulation
        A full-state formulation (y = [q, q_dot] and W).
    terms : SensitivityTerms
    S0 : ndarray (2n, k)
        The initial sensitivities.
    error_control : bool
    """

    full_state = False

    def __init__(self, inner: Formulation, terms, S0: np.ndarray, error_control: bool = True):
        super().__init__(inner.dynamics, inner.options)
        self.inner, self.terms = inner, terms
        self.name, self.description = inner.name, inner.description
        self.modifies_state = inner.modifies_state
        self.nw, self.work_scale = inner.nw, inner.work_scale
        self.k = terms.k
        self.size = 2 * self.n + inner.nw  # the inner state's length
        self.sigma = 1.0 if error_control else OUT_OF_ERROR_CONTROL_SCALE
        self.S0 = np.asarray(S0, dtype=float)

    def initial(self, t0, q0, q_dot0, work=0.0):
        y = self.inner.initial(t0, q0, q_dot0, work)
        return np.concatenate([y, self.S0.T.ravel() / self.sigma])

    def matrix(self, y: np.ndarray) -> np.ndarray:
        """S (2n, k) held by the augmented state ``y``."""
        return y[self.size:].reshape(self.k, 2 * self.n).T * self.sigma

    def sensitivities(self, y: np.ndarray) -> np.ndarray:
        """S as the result stores it: (k, 2n), d q/d p then d q_dot/d p per target."""
        return self.matrix(y).T.copy()

    def work(self, y):
        return self.inner.work(y[:self.size])

    def state(self, t, y):
        return self.inner.state(t, y[:self.size])

    def rhs(self, t, y):
        n, dyn = self.n, self.dynamics
        inner_y = y[:self.size]
        q, q_dot = inner_y[:n], inner_y[n:2 * n]
        f = self.inner.rhs(t, inner_y)
        M, Q, A, _ = dyn.terms(t, q, q_dot)
        cal = dyn.calibration
        D_y, D_p = self.terms.acceleration_derivatives(
            t, q, q_dot, dyn.p, M, Q, A, f[n:2 * n],
            redundant=cal is not None and cal.kind == "redundant")
        S = self.matrix(y)
        rate = np.vstack([S[n:], D_y @ S + D_p])
        return np.concatenate([f, rate.T.ravel() / self.sigma])

    def after_step(self, t, y):
        corrected = self.inner.after_step(t, y[:self.size])
        if corrected is None:
            return None
        n = self.n
        q, q_dot = corrected[:n], corrected[n:2 * n]
        S = project_sensitivities(self.terms, self.model, self.dynamics.p, t, q, q_dot,
                                  self.matrix(y))
        return np.concatenate([corrected, S.T.ravel() / self.sigma])

    def info(self):
        return {**self.inner.info(), "sensitivities": ", ".join(
            t.name for t in self.terms.targets),
            "sensitivity_error_control": self.sigma == 1.0}


def project_sensitivities(terms, model, p: np.ndarray, t: float, q: np.ndarray,
                          q_dot: np.ndarray, S: np.ndarray) -> np.ndarray:
    """S (2n, k) projected onto the linearised constraints at (t, q, q_dot) in the
    M-weighted norm (see the module): S_q first, then S_q_dot at the new S_q."""
    n = len(q)
    S = S.copy()
    M = model.mass_matrix(t, q, p)
    phi_q, phi_p, g_q, g_v, g_p = terms.constraint_derivatives(t, q, q_dot, p)
    if terms.h:
        S[:n] -= _weighted_correction(M, phi_q, phi_q @ S[:n] + phi_p)
    if terms.m:
        S[n:] -= _weighted_correction(M, g_v, g_q @ S[:n] + g_v @ S[n:] + g_p)
    return S


def _weighted_correction(M: np.ndarray, J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The smallest change dx in the M norm with J dx = r: M^-1 J^T (J M^-1 J^T)^+ r."""
    W = np.linalg.solve(M, J.T)
    return W @ np.linalg.lstsq(J @ W, r, rcond=None)[0]
