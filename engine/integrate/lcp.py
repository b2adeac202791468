"""Gauss's principle with inequalities: the small convex QP behind impacts and contact forces.

Both the impact law and the contact forces of active unilateral rows are one problem,

    minimise  1/2 (x - x0)^T M (x - x0)
    subject to  A x = b          (the bilateral rows: equalities)
                H x >= h         (the unilateral rows at contact: inequalities)

with x = q_dot+ (impact: x0 = q_dot-, H = G, h = -e g_dot- - g_t) or x = q_ddot (contact:
x0 = M^{-1} Q, H = G, h = -rest). Its KKT conditions are M (x - x0) = A^T mu + H^T Lam,
Lam >= 0, H x - h >= 0, Lam^T (H x - h) = 0: the linear complementarity problem of the
impulses (or forces) Lam. Where every Lam comes out positive it is the pseudoinverse step
of Eq. (5)'s kind; with redundant contacts the inequality form is what keeps every
multiplier pushing (a minimum-norm lambda can be negative while a pushing set exists).

It is solved exactly (no iteration to a tolerance) by reduction to a least-distance
problem (Lawson & Hanson, *Solving Least Squares Problems*, ch. 23) and that to a
non-negative least-squares problem (scipy.optimize.nnls, an active-set method):

1. whiten with M = L L^T, z = L^T x: minimise |z - z0|^2 / 2;
2. eliminate the equalities: z = z_p + Z y with z_p = B^+ b, B = A L^{-T}, Z an
   orthonormal basis of null(B) (SVD; rank cut-off RANK_RCOND);
3. the least-distance problem min |u|^2 / 2 s.t. C u >= d (u = y - Z^T (z0 - z_p),
   C = H L^{-T} Z) is solved by the NNLS problem min |E w - f| (w >= 0) with E = [C^T;
   d^T], f = (0, ..., 0, 1): with r = E w - f, u = -r[:-1] / r[-1] and the multipliers
   Lam = w / (-r[-1]); r = 0 means C u >= d has no solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative singular-value cut-off of the equality rows' rank (as the dynamics' own).
RANK_RCOND = 1e-10
#: |r| of the NNLS problem below this means the inequalities have no common solution.
INFEASIBLE_RESIDUAL = 1e-12


class InfeasibleContact(ValueError):
    """The inequalities H x >= h admit no x with A x = b (incompatible contacts)."""


@dataclass(frozen=True)
class GaussSolution:
    """The minimiser and its multipliers.

    Attributes
    ----------
    x : ndarray (n,)
    lam : ndarray (k,)
        The multipliers of H x >= h (>= 0, zero where the inequality is strict):
        impulses or forces of the unilateral rows, in the units of H^T lam = M (x - x0).
    slack : ndarray (k,)
        H x - h (>= 0 up to rounding).
    """

    x: np.ndarray
    lam: np.ndarray
    slack: np.ndarray


def least_distance(C: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u (p,) of least norm with C u >= d, and its multipliers w (k,) (u = C^T w).

    Parameters
    ----------
    C : ndarray (k, p)
    d : ndarray (k,)

    Raises
    ------
    InfeasibleContact
        C u >= d has no solution.
    """
    from scipy.optimize import nnls

    k, p = C.shape
    if k == 0 or float(d.max()) <= 0.0:
        return np.zeros(p), np.zeros(k)  # u = 0 satisfies every row: nothing pushes
    scale = float(np.abs(d).max())
    ds = d / scale  # scaled so that the NNLS problem's last row is O(1)
    E = np.vstack([C.T, ds[None, :]])
    f = np.zeros(p + 1)
    f[-1] = 1.0
    w, _ = nnls(E, f, maxiter=50 * max(k, 3))
    r = E @ w - f
    if not (r[-1] < -INFEASIBLE_RESIDUAL):
        raise InfeasibleContact("the unilateral inequalities at contact have no common "
                                "solution")
    u = -r[:-1] / r[-1] * scale
    return u, w / (-r[-1]) * scale


def gauss_with_inequalities(M: np.ndarray, x0: np.ndarray, A: np.ndarray, b: np.ndarray,
                            H: np.ndarray, h: np.ndarray) -> GaussSolution:
    """The solution of the QP of the module.

    Parameters
    ----------
    M : ndarray (n, n)
        Symmetric positive definite.
    x0 : ndarray (n,)
    A : ndarray (m, n), b : ndarray (m,)
        Equalities (m may be 0); dependent rows are solved in the least-squares sense.
    H : ndarray (k, n), h : ndarray (k,)
        Inequalities (k may be 0).

    Returns
    -------
    GaussSolution
    """
    n = len(x0)
    L = np.linalg.cholesky(M)
    z0 = L.T @ x0
    B = np.linalg.solve(L, A.T).T if A.size else np.zeros((0, n))
    Hw = np.linalg.solve(L, H.T).T if H.size else np.zeros((0, n))
    if B.shape[0]:
        U, s, Vt = np.linalg.svd(B, full_matrices=True)
        rank = int((s > RANK_RCOND * s.max(initial=0.0)).sum()) if s.size else 0
        z_p = Vt[:rank].T @ ((U[:, :rank].T @ b) / s[:rank])
        Z = Vt[rank:].T
    else:
        z_p, Z = np.zeros(n), np.eye(n)
    y0 = Z.T @ (z0 - z_p)
    C = Hw @ Z
    d = h - Hw @ z_p - C @ y0
    u, lam = least_distance(C, d)
    z = z_p + Z @ (y0 + u)
    x = np.linalg.solve(L.T, z)
    return GaussSolution(x, lam, H @ x - h if H.size else np.zeros(0))


def dependent_groups(M: np.ndarray, A: np.ndarray, H: np.ndarray) -> np.ndarray:
    """The groups of linearly dependent inequality rows, given the equalities.

    Rows of H are dependent (beside A x = b) where a combination of them vanishes on
    null(A): their multipliers are then not unique (the same force can be shared among
    them in many ways), and a row's own multiplier says nothing about whether the group
    still pushes. Rows are grouped by the dependencies they take part in.

    Parameters
    ----------
    M : ndarray (n, n)
    A : ndarray (m, n)
    H : ndarray (k, n)

    Returns
    -------
    ndarray of int (k,)
        Each row's group label (rows with the same label are one group); -1 where the
        row takes part in no dependency.
    """
    k, n = H.shape
    labels = -np.ones(k, dtype=int)
    if k < 2:
        return labels
    L = np.linalg.cholesky(M)
    Hw = np.linalg.solve(L, H.T).T
    if A.size:
        B = np.linalg.solve(L, A.T).T
        U, s, Vt = np.linalg.svd(B, full_matrices=True)
        rank = int((s > RANK_RCOND * s.max(initial=0.0)).sum()) if s.size else 0
        Hw = Hw @ Vt[rank:].T
    U, s, _ = np.linalg.svd(Hw, full_matrices=True)
    rank = int((s > RANK_RCOND * s.max(initial=0.0)).sum()) if s.size else 0
    N = U[:, rank:]  # the dependencies w (H_w^T w = 0) among the rows
    if N.shape[1] == 0:
        return labels
    coupled = np.abs(N @ N.T) > RANK_RCOND  # rows sharing a dependency
    for i in range(k):
        if labels[i] >= 0 or not coupled[i, i]:
            continue
        stack, labels[i] = [i], i
        while stack:
            j = stack.pop()
            for r in np.flatnonzero(coupled[j] & (labels < 0)):
                labels[r] = i
                stack.append(r)
    return labels
