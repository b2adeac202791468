"""Numeric evaluation of the explicit equation of constrained motion (Eq. 5).

Given M, Q, A, b at one state,

    q_ddot = a + M^{-1} A^T K^+ (b - A a),   a = M^{-1} Q,   K = A M^{-1} A^T.

With the Cholesky factor M = L L^T and B = A L^{-T} (so K = B B^T),
q_ddot = a + L^{-T} B^+ (b - A a): the Moore-Penrose solution handles redundant or
dependent constraints. The fast path factors K by Cholesky; when K is singular or badly
conditioned the minimum-norm least-squares solution of B y = b - A a (SVD) is used instead,
so no symbolic inverse is ever formed and no ill-conditioned solve is trusted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .numeric import CompiledModel

#: K's Cholesky factor is trusted when (min diag / max diag)^2 exceeds this (cond(K) < 1e10);
#: otherwise the SVD path is taken (np.linalg.solve at cond ~ 3e15 silently returns garbage).
GRAM_MIN_RECIPROCAL_CONDITION = 1e-10
#: Relative singular-value cut-off of the rank decision and the SVD path.
RANK_RCOND = 1e-10


class DynamicsError(RuntimeError):
    """The equation of motion cannot be evaluated at a state (message says why)."""


@dataclass
class Acceleration:
    q_ddot: np.ndarray  # (n,)
    used_svd: bool
    rank: int | None  # known only when the SVD path ran


class ConstrainedDynamics:
    """Eq. (5) evaluated numerically for one compiled model and parameter vector.

    Parameters
    ----------
    model : CompiledModel
    p : ndarray, shape (k,)
        Parameter values.
    identity_mass : bool
        Skip the Cholesky factorization when M is the identity.
    """

    def __init__(self, model: CompiledModel, p: np.ndarray, b_correction=None):
        self.model = model
        self.p = p
        self.n, self.m = model.n, model.m
        self.identity_mass = model.system.is_identity_mass
        #: (t, q, q_dot, p) -> (M, Q, A, b); the compiled backend installs its own.
        self.evaluate_terms = None
        #: Optional callable (t, q, q_dot) -> (m,) added to b (Baumgarte stabilization).
        self.b_correction = b_correction
        self.n_evaluations = 0

    def terms(self, t: float, q: np.ndarray, q_dot: np.ndarray):
        """M (n,n), Q (n,), A (m,n), b (m,) at one state."""
        if self.evaluate_terms is None:
            self.evaluate_terms = self.model.dynamics  # generated on first use
        M, Q, A, b = self.evaluate_terms(t, q, q_dot, self.p)
        n, m = self.n, self.m
        M = np.asarray(M, dtype=float).reshape(n, n)
        Q = np.asarray(Q, dtype=float).reshape(n)
        A = np.asarray(A, dtype=float).reshape(m, n)
        b = np.asarray(b, dtype=float).reshape(m)
        if self.b_correction is not None and m:
            b = b + self.b_correction(t, q, q_dot)
        return M, Q, A, b

    def factor_mass(self, M: np.ndarray, t: float, q: np.ndarray) -> np.ndarray | None:
        if self.identity_mass:
            return None
        if not np.all(np.isfinite(M)):
            raise DynamicsError(f"mass matrix is not finite at t={t:.17g}, q={_fmt_vec(q)}")
        try:
            return np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            raise DynamicsError(
                f"mass matrix is not positive definite at t={t:.17g}, q={_fmt_vec(q)} "
                f"(smallest eigenvalue {np.linalg.eigvalsh((M + M.T) / 2).min():.3e})"
            ) from None

    def acceleration(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> Acceleration:
        """q_ddot (n,) of Eq. (5) at (t, q, q_dot).

        Raises
        ------
        DynamicsError
            When M is not positive definite or the result is not finite.
        """
        result = self._acceleration(t, q, q_dot)
        if not np.all(np.isfinite(result.q_ddot)):
            raise DynamicsError(f"the acceleration is not finite (NaN/Inf) at t={t:.17g}, "
                                f"q={_fmt_vec(q)}, q_dot={_fmt_vec(q_dot)}")
        return result

    def _acceleration(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> Acceleration:
        from scipy.linalg import cho_solve, solve_triangular  # not needed by compiled runs

        self.n_evaluations += 1
        M, Q, A, b = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        a = Q if L is None else cho_solve((L, True), Q)
        if not self.m:
            return Acceleration(a, False, None)
        r = b - A @ a
        B = A if L is None else solve_triangular(L, A.T, lower=True).T
        K = B @ B.T
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(r))):
            return Acceleration(np.full(self.n, np.nan), False, None)
        try:
            Lk = np.linalg.cholesky(K)
            d = np.diag(Lk)
            if (d.min() / d.max()) ** 2 > GRAM_MIN_RECIPROCAL_CONDITION:
                y = B.T @ cho_solve((Lk, True), r)
                correction = y if L is None else solve_triangular(L.T, y, lower=False)
                return Acceleration(a + correction, False, None)
        except np.linalg.LinAlgError:
            pass
        y, _, rank, _ = np.linalg.lstsq(B, r, rcond=RANK_RCOND)
        correction = y if L is None else solve_triangular(L.T, y, lower=False)
        return Acceleration(a + correction, True, int(rank))

    def multipliers(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> tuple[np.ndarray,
                                                                               np.ndarray]:
        """(lambda (m,), Q^c (n,)): minimum-norm multipliers K^+ (b - A a) and A^T lambda."""
        from scipy.linalg import cho_solve, solve_triangular

        M, Q, A, b = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        a = Q if L is None else cho_solve((L, True), Q)
        if not self.m:
            return np.zeros(0), np.zeros(self.n)
        B = A if L is None else solve_triangular(L, A.T, lower=True).T
        lam = np.linalg.pinv(B @ B.T, rcond=RANK_RCOND, hermitian=True) @ (b - A @ a)
        return lam, A.T @ lam

    def rank(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> int:
        """Numerical rank of A at a state."""
        if not self.m:
            return 0
        _, _, A, _ = self.terms(t, q, q_dot)
        s = np.linalg.svd(A, compute_uv=False)
        return int((s > RANK_RCOND * max(1.0, s.max(initial=0.0))).sum())


def _fmt_vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.10g}" for x in np.asarray(v).ravel()) + "]"
