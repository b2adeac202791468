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
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine.numeric.banded_gram import clearly_full_rank, clearly_full_rank_sparse
from cdyn.engine.numeric.mass_check import (
    MASS_MIN_RECIPROCAL_CONDITION,
    NOT_POSITIVE_DEFINITE,
    SINGULAR,
    describe,
    pivot_reciprocal_condition,
)

if TYPE_CHECKING:
    from collections.abc import Callable

    from cdyn.engine.numeric.interface import NumericModel

#: K's Cholesky factor is trusted when (min diag / max diag)^2 exceeds this (cond(K) < 1e10);
#: otherwise the SVD path is taken (np.linalg.solve at cond ~ 3e15 silently returns garbage).
GRAM_MIN_RECIPROCAL_CONDITION = 1e-10
#: Relative singular-value cut-off of the rank decision and the SVD path.
RANK_RCOND = 1e-10
#: Above this many entries of A (m x n), the rank at the initial state is first decided
#: without the full SVD (190 s for a chain of 3000 links, m = 3000, n = 6000, most of
#: the run): from the sparse Gram matrix B B^T when B is sparse and clearly of full rank
#: (:func:`clearly_full_rank`, O(nonzeros)), else from the singular values alone
#: (LAPACK without U and V); U is computed only when the rank is short. Smaller systems
#: keep the one full SVD (bit for bit).
RANK_VALUES_FIRST_ABOVE = 1_000_000
#: Constraints that are dependent only on the constraint manifold (Example 6B plus its
#: integral, Eq. 96) are numerically independent off it: their extra singular value is of
#: the size of the drift. Singular values beyond the rank found at the initial state are
#: treated as such drift, and dropped, below this fraction of the largest one; above it
#: the rank is taken to have risen and the run stops (no silent change of the motion:
#: with them kept, q_ddot = A^+ b ignores the forces).
REDUNDANT_RCOND = 1e-4
#: An accepted state whose r0-th singular value of A (r0 = rank at the start) falls below
#: this fraction of the scale of A is a rank loss (tangent constraints, a vanishing
#: gradient): the constraint force needed to stay on the constraints grows without bound,
#: and an integrator that steps across the point lands on another branch with a velocity
#: jump. Measured (specs/stiff, rtol 1e-10): on the tangent cylinders the
#: smallest margin at an accepted state before a method steps across is 8.5e-6 (RK45),
#: 3.2e-5 (BDF), 2.5e-6 (LSODA); the genuine orbit of Example 2 at g = 1/4, which passes
#: the singular point closely but smoothly, has 4.7e-4 with every method. 1e-4 separates
#: them; an orbit that really passes closer than that stops with this diagnosis.
RANK_LOSS_RCOND = 1e-4
#: Relative inconsistency |U_perp^T (b - A a)| above which A q_ddot = b has no solution at
#: a rank-deficient initial state (a singular configuration, e.g. Example 2 at (-1/2, -1)).
INCONSISTENCY_RTOL = 1e-8
#: Up to this size the triangular solves use numpy (solve_lower): scipy.linalg's import is
#: 0.2-0.3 s, a third of a warm compiled Radau run whose Jacobian is assembled here; above
#: it numpy's O(n^3) LU of a triangular matrix costs more than scipy's O(n^2) solve.
NUMPY_SOLVE_MAX_N = 16


class DynamicsError(RuntimeError):
    """The equation of motion cannot be evaluated at a state (message says why)."""


class RankLossError(DynamicsError):
    """A has lost (or, for dependent constraints, gained) rank: a singular configuration."""


class SingularMassError(DynamicsError):
    """M is singular (or numerically so) at a state: no acceleration is determined."""


@dataclass
class RankCalibration:
    """The rank of A at the consistent initial state and what it means for the run.

    Attributes
    ----------
    rank : int
        Numerical rank r0 of A at the start.
    kind : {"none", "full", "redundant", "singular"}
        "none": no constraints; "full": r0 = m; "redundant": r0 < m with A q_ddot = b
        solvable (dependent constraints, kept at rank r0 along the run); "singular":
        r0 < m and A q_ddot = b has no solution (no finite constraint force exists).
    scale : float
        Largest singular value of A at the start (the reference of the rank tests).
    note : str
        One sentence for the result's notes ('' when there is nothing to say).
    """

    rank: int
    kind: str
    scale: float
    note: str = ""


@dataclass
class Acceleration:
    q_ddot: np.ndarray  # (n,)
    used_svd: bool
    rank: int | None  # known only when the SVD path ran
    M: np.ndarray | None = None  # (n, n): the mass matrix it was solved with


class ConstrainedDynamics:
    """Eq. (5) evaluated numerically for one numeric model and parameter vector.

    Parameters
    ----------
    model : NumericModel
        Its ``is_identity_mass`` skips the Cholesky factorization of M.
    p : ndarray, shape (k,)
        Parameter values.
    b_correction : callable, optional
        ``(t, q, q_dot) -> (m,)`` added to b (Baumgarte stabilization sets it).
    terms : callable, optional
        ``(t, q, q_dot, p) -> (M, Q, A, b)``, the evaluator of the terms of Eq. (5);
        default ``model.dynamics`` (for a lambdified model, generated on first use).
    constraint_nonzeros : callable, optional
        ``(t, q, q_dot, p) -> (rows, columns, values)`` (nnz,) of A's structural nonzeros
        (the same values as ``terms``' A), or None when it cannot say: the rank
        calibration of a large system with M = I then reads A sparse.
    """

    def __init__(self, model: NumericModel, p: np.ndarray, b_correction=None,
                 terms: Callable | None = None, constraint_nonzeros: Callable | None = None):
        self.model = model
        self._constraint_nonzeros = constraint_nonzeros
        self.p = p
        self.n, self.m = model.n, model.m
        self.identity_mass = model.is_identity_mass
        self._evaluate_terms = terms
        #: Optional callable (t, q, q_dot) -> (m,) added to b (Baumgarte stabilization).
        self.b_correction = b_correction
        self.n_evaluations = 0
        #: Set by :meth:`calibrate_rank`; None means no rank expectation (every rank is
        #: accepted, the Moore-Penrose solution at cut-off RANK_RCOND).
        self.calibration: RankCalibration | None = None

    def terms(self, t: float, q: np.ndarray, q_dot: np.ndarray):
        """M (n,n), Q (n,), A (m,n), b (m,) at one state."""
        if self._evaluate_terms is None:
            self._evaluate_terms = self.model.dynamics  # generated on first use
        M, Q, A, b = self._evaluate_terms(t, q, q_dot, self.p)
        n, m = self.n, self.m
        M = np.asarray(M, dtype=float).reshape(n, n)
        Q = np.asarray(Q, dtype=float).reshape(n)
        A = np.asarray(A, dtype=float).reshape(m, n)
        b = np.asarray(b, dtype=float).reshape(m)
        if self.b_correction is not None and m:
            b = b + self.b_correction(t, q, q_dot)
        return M, Q, A, b

    def factor_mass(self, M: np.ndarray, t: float, q: np.ndarray) -> np.ndarray | None:
        """The Cholesky factor L (n, n) of M, or None for the identity.

        Raises
        ------
        DynamicsError
            When M is not finite.
        SingularMassError
            When M fails the test of :mod:`cdyn.engine.numeric.mass_check` (not positive
            definite, or 1/cond(M) below MASS_MIN_RECIPROCAL_CONDITION): the message names
            the coordinates along which M degenerates and how ill-conditioned it is."""
        if self.identity_mass:
            return None
        if not np.all(np.isfinite(M)):
            raise DynamicsError(f"mass matrix is not finite at t={t:.17g}, q={format_vector(q)}")
        try:
            L = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            raise SingularMassError(self._mass_message(M, t, q, NOT_POSITIVE_DEFINITE)) from None
        if pivot_reciprocal_condition(L) < MASS_MIN_RECIPROCAL_CONDITION:
            raise SingularMassError(self._mass_message(M, t, q, SINGULAR))
        return L

    def _mass_message(self, M: np.ndarray, t: float, q: np.ndarray, kind: str) -> str:
        found = describe(M, list(self.model.coordinates), kind)
        return "mass matrix " + found.reason(f" at t={t:.17g}, q={format_vector(q)}")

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
                                f"q={format_vector(q)}, q_dot={format_vector(q_dot)}")
        return result

    def _acceleration(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> Acceleration:
        self.n_evaluations += 1
        M, Q, A, b = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        a = Q if L is None else cho_solve(L, Q)
        if not self.m:
            return Acceleration(a, False, None, M)
        r = b - A @ a
        B = A if L is None else solve_lower(L, A.T).T
        K = B @ B.T
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(r))):
            return Acceleration(np.full(self.n, np.nan), False, None, M)
        y, used_svd, rank = self._min_norm_solve(B, K, r, t, q, A)
        correction = y if L is None else solve_lower(L, y, transpose=True)
        return Acceleration(a + correction, used_svd, rank, M)

    def work_rate(self, t: float, q: np.ndarray, q_dot: np.ndarray,
                  acc: Acceleration) -> float:
        """dW/dt = w0 + (M q_dot) . q_ddot at a state whose acceleration ``acc`` is known:
        the power of every force but -dV/dq, with the explicit rates of M and V
        (:attr:`cdyn.engine.model.system.ConstrainedSystem.work_rate_terms`). Only for a
        model with ``has_energy``."""
        _, w0 = self.model.energy(t, q, q_dot, self.p)
        rate = w0 + float((acc.M @ q_dot) @ acc.q_ddot)
        if not np.isfinite(rate):
            raise DynamicsError(f"the work rate of the energy balance is not finite at "
                                f"t={t:.17g}, q={format_vector(q)}, "
                                f"q_dot={format_vector(q_dot)}")
        return rate

    def _min_norm_solve(self, B, K, r, t, q, A):
        """(y (n,), used_svd, rank): the minimum-norm solution of B y = r, y = B^+ r.

        Cholesky of K = B B^T when the constraints are independent and K is well
        conditioned; else an SVD of B whose rank follows the initial calibration:
        dependent constraints keep the start rank r0 (drift-sized singular values are
        dropped), and a rank below r0 is a rank loss (DynamicsError)."""
        cal = self.calibration
        if cal is None or cal.kind == "full":
            try:
                Lk = np.linalg.cholesky(K)
                d = np.diag(Lk)
                if (d.min() / d.max()) ** 2 > GRAM_MIN_RECIPROCAL_CONDITION:
                    return B.T @ cho_solve(Lk, r), False, None
            except np.linalg.LinAlgError:
                pass
        U, s, Vt = np.linalg.svd(B, full_matrices=False)
        scale = max(s.max(initial=0.0), cal.scale if cal is not None else 0.0)
        rank = int((s > RANK_RCOND * scale).sum()) if scale > 0 else 0
        if cal is not None and cal.kind in ("full", "redundant"):
            if rank < cal.rank:
                raise RankLossError(self._rank_loss_message(t, q, A, cal.rank))
            if cal.kind == "redundant":
                kept = int((s > REDUNDANT_RCOND * scale).sum())
                if kept > cal.rank:
                    raise RankLossError(
                        f"the rank of A rose from {cal.rank} (at the start: dependent "
                        f"constraints) to {kept} at t={t:.17g}, q={format_vector(q)} "
                        f"(singular value {s[cal.rank]:.3g} of {scale:.3g}): either the "
                        "constraints stopped being dependent or the drift off them is "
                        "large; tighten rtol/atol or use formulation: projection")
                rank = cal.rank
        sigma = s[:rank].reshape(-1, *([1] * (np.ndim(r) - 1)))  # r may be (m,) or (m, k)
        y = Vt[:rank].T @ ((U[:, :rank].T @ r) / sigma)
        return y, True, rank

    def _rank_loss_message(self, t, q, A, rank0: int, margin: float | None = None) -> str:
        s = np.linalg.svd(A, compute_uv=False) if A.size else np.zeros(0)
        if margin is None:
            now = int((s > RANK_RCOND * s.max(initial=0)).sum())
            how = f"rank {rank0} at the start, {now} now"
        else:
            how = (f"sigma_{rank0}/sigma_1 = {margin:.3g} < {RANK_LOSS_RCOND:g} (rank "
                   f"{rank0} at the start)")
        return (f"the constraint Jacobian A lost rank at t={t:.17g}, q={format_vector(q)}: "
                f"{how}; {self.dependent_constraints(A, rank0)} (a singular configuration: "
                "the constraint force needed to stay on the constraints grows without "
                "bound, and the motion past it is not determined by Eq. (5))")

    def dependent_constraints(self, A: np.ndarray, rank0: int) -> str:
        """Which constraint rows take part in the directions lost below rank r0."""
        from cdyn.engine.numeric.initial import constraint_labels

        if rank0 == 0:
            return "no constraint rank to lose"
        U, s, _ = np.linalg.svd(A)
        lost = U[:, rank0 - 1:]  # left singular vectors from the r0-th on
        weight = np.sqrt((lost**2).sum(axis=1))
        h = self.model.h
        position_rows, velocity_rows = constraint_labels(h, self.m - h)
        labels = position_rows + velocity_rows[h:]  # the rows of A: phi_ddot, then psi_dot
        names = [labels[i] for i in np.flatnonzero(weight > 0.2)]
        return ("the rows of " + ", ".join(names) + " become dependent") if len(names) > 1 \
            else f"the gradient of {names[0] if names else 'a constraint'} vanishes"

    # --- rank expectation -------------------------------------------------------------
    def calibrate_rank(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> RankCalibration:
        """Record the rank of A at the consistent initial state (see RankCalibration).

        The run then keeps that rank: dependent constraints stay dependent (their
        drift-sized singular values are dropped), and a lower rank is a rank loss."""
        if not self.m:
            self.calibration = RankCalibration(0, "none", 0.0)
            return self.calibration
        if self.identity_mass and self.m * self.n > RANK_VALUES_FIRST_ABOVE:
            scale_b = self._sparse_full_rank_scale(t, q, q_dot)
            if scale_b is not None:
                self.calibration = RankCalibration(self.m, "full", scale_b)
                return self.calibration
        M, Q, A, b = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        # numpy only (here and in rank_margin): a compiled run imports no scipy (0.2 s)
        a = Q if L is None else np.linalg.solve(L.T, np.linalg.solve(L, Q))
        B = A if L is None else np.linalg.solve(L, A.T).T
        if B.size > RANK_VALUES_FIRST_ABOVE:
            scale_b = clearly_full_rank(B)
            if scale_b is None:
                s = np.linalg.svd(B, compute_uv=False)
                scale_b = s.max(initial=0.0)
                if not (scale_b > 0 and int((s > RANK_RCOND * scale_b).sum()) == self.m):
                    scale_b = None
            if scale_b is not None:
                self.calibration = RankCalibration(self.m, "full", float(scale_b))
                return self.calibration
        U, s, _ = np.linalg.svd(B)
        scale_b = s.max(initial=0.0)
        rank = int((s > RANK_RCOND * scale_b).sum()) if scale_b > 0 else 0
        if rank == self.m:
            self.calibration = RankCalibration(rank, "full", float(scale_b))
            return self.calibration
        r = b - A @ a
        outside = float(np.linalg.norm(U[:, rank:].T @ r))
        size = float(np.linalg.norm(b) + np.linalg.norm(A @ a)) + 1e-300
        if outside > INCONSISTENCY_RTOL * max(size, 1.0):
            which = self.dependent_constraints(A, rank + 1) if scale_b > 0 else \
                "A = 0: every constraint gradient vanishes"
            note = (f"A has rank {rank} < m = {self.m} at the initial state t={t:.17g} and "
                    f"A q_ddot = b has no solution there (inconsistency {outside:.3g}): "
                    f"{which}; a singular configuration (no finite constraint force keeps "
                    "the motion on the constraints)")
            self.calibration = RankCalibration(rank, "singular", float(scale_b), note)
        else:
            note = (f"rank A = {rank} < m = {self.m} at the initial state: dependent "
                    f"constraints, solved by the Moore-Penrose inverse at rank {rank} "
                    "along the run (singular values beyond it below "
                    f"{REDUNDANT_RCOND:g} of the largest are drift)")
            self.calibration = RankCalibration(rank, "redundant", float(scale_b), note)
        return self.calibration

    def _sparse_full_rank_scale(self, t: float, q: np.ndarray, q_dot: np.ndarray
                                ) -> float | None:
        """sigma_max(A) when A (M = I: B = A) read from its structural nonzeros is clearly
        of full rank (:func:`clearly_full_rank_sparse`, on the same matrix the dense path
        gives it), else None: the dense path decides. The m x n array (144 MB for the
        chain of 3000 links, most of the rank calibration's time) is never made."""
        if self._constraint_nonzeros is None:
            return None
        found = self._constraint_nonzeros(t, q, q_dot, self.p)
        if found is None:
            return None
        from scipy import sparse

        rows, cols, values = found
        S = sparse.csr_matrix((values, (rows, cols)), shape=(self.m, self.n))
        S.eliminate_zeros()  # as csr_matrix of the dense A: its zeros are not entries
        scale_b = clearly_full_rank_sparse(S)
        return None if scale_b is None else float(scale_b)

    def rank_margin(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> float:
        """sigma_r0(A) / scale at a state (r0 = calibrated rank; inf when there is none).

        Raises
        ------
        DynamicsError
            When it falls below RANK_LOSS_RCOND (a rank loss along the trajectory)."""
        cal = self.calibration
        if cal is None or cal.kind not in ("full", "redundant") or cal.rank == 0:
            return float("inf")
        M, _, A, _ = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        B = A if L is None else np.linalg.solve(L, A.T).T
        s = np.linalg.svd(B, compute_uv=False)
        margin = float(s[cal.rank - 1] / max(s[0], cal.scale))
        if margin < RANK_LOSS_RCOND:
            raise RankLossError(self._rank_loss_message(t, q, A, cal.rank, margin))
        return margin

    def prepare_jacobian(self) -> None:
        """Generate what :meth:`acceleration_jacobian` needs now (the model's term
        derivatives, which a warm model derives from its spec), so an implicit run pays it
        in setup, not in its first step. No scipy: the assembly solves with numpy (n <=
        ANALYTIC_JACOBIAN_MAX_N <= NUMPY_SOLVE_MAX_N), and scipy.linalg's import was 0.2-0.3 s
        of every warm compiled Radau run."""
        self.model.term_derivatives  # noqa: B018

    def acceleration_jacobian(self, t: float, q: np.ndarray, q_dot: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray] | None:
        """(d q_ddot/d q (n,n), d q_ddot/d q_dot (n,n)) at a state, or None when the model
        has no term derivatives (n too large) or the result is not finite.

        Differentiating M q_ddot = Q + A^T lam and A q_ddot = b along a direction gives
        M dq_ddot - A^T dlam = dQ + dA^T lam - dM q_ddot and A dq_ddot = db - dA q_ddot:
        the same constrained solve as Eq. (5) with Q -> r1 and b -> r2, so every column
        reuses this state's factorizations and the rank decision of the acceleration."""
        derivatives = self.model.term_derivatives
        if derivatives is None or self.b_correction is not None or self.m != self.model.m:
            return None  # (m > model.m: rows appended to A, b that the derivatives lack)
        n, m = self.n, self.m
        parts = [np.asarray(x, dtype=float) for x in derivatives(t, q, q_dot, self.p)]
        dM = np.stack([x.reshape(n, n) for x in parts[:n]])  # (n, n, n): dM[j] = dM/dq_j
        dQ = np.hstack([parts[n].reshape(n, n), parts[n + 1].reshape(n, n)])  # (n, 2n)
        M, Q, A, b = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        q_ddot = self.acceleration(t, q, q_dot).q_ddot
        R1 = dQ.copy()
        R1[:, :n] -= np.einsum("jik,k->ij", dM, q_ddot)
        if m:
            k = n + 2
            dA = np.stack([x.reshape(m, n) for x in parts[k:k + 2 * n]])  # (2n, m, n)
            dB = np.hstack([parts[k + 2 * n].reshape(m, n),
                            parts[k + 2 * n + 1].reshape(m, n)])  # (m, 2n)
            lam = np.linalg.lstsq(A.T, M @ q_ddot - Q, rcond=None)[0]
            R1 += np.einsum("jmi,m->ij", dA, lam)
            R2 = dB - np.einsum("jmi,i->mj", dA, q_ddot)
        a_R = R1 if L is None else cho_solve(L, R1)
        J = a_R
        if m:
            B = A if L is None else solve_lower(L, A.T).T
            y, _, _ = self._min_norm_solve(B, B @ B.T, R2 - A @ a_R, t, q, A)
            J = a_R + (y if L is None else solve_lower(L, y, transpose=True))
        if not np.all(np.isfinite(J)):
            return None
        return J[:, :n], J[:, n:]

    def multipliers(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> tuple[np.ndarray,
                                                                               np.ndarray]:
        """(lambda (m,), Q^c (n,)): minimum-norm multipliers K^+ (b - A a) and A^T lambda."""
        M, Q, A, b = self.terms(t, q, q_dot)
        L = self.factor_mass(M, t, q)
        a = Q if L is None else cho_solve(L, Q)
        if not self.m:
            return np.zeros(0), np.zeros(self.n)
        B = A if L is None else solve_lower(L, A.T).T
        lam = np.linalg.pinv(B @ B.T, rcond=RANK_RCOND, hermitian=True) @ (b - A @ a)
        return lam, A.T @ lam

def solve_lower(L: np.ndarray, B: np.ndarray, transpose: bool = False) -> np.ndarray:
    """x with L x = B (L^T x = B when ``transpose``) for a lower triangular L (n, n) and B
    of shape (n,) or (n, k).

    Up to NUMPY_SOLVE_MAX_N numpy's LU solves it (accurate for a triangular matrix, and a
    compiled run then imports no scipy); above it scipy's O(n^2) triangular solve."""
    if L.shape[0] <= NUMPY_SOLVE_MAX_N:
        return np.linalg.solve(L.T if transpose else L, B)
    from scipy.linalg import solve_triangular

    return solve_triangular(L, B, lower=True, trans=1 if transpose else 0)


def cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """x with L L^T x = B (L the lower Cholesky factor, B (n,) or (n, k))."""
    return solve_lower(L, solve_lower(L, B), transpose=True)


def format_vector(v: np.ndarray) -> str:
    """A vector in messages: its entries to 10 significant digits."""
    return "[" + ", ".join(f"{x:.10g}" for x in np.asarray(v).ravel()) + "]"

