"""Damped Newton and nearest-point projection onto {x : F(x) = 0}.

The two solvers of consistent initial data (:mod:`.initial`, :mod:`.completion`) and of
the projection formulation: :func:`newton` moves only chosen entries (the unknowns the
spec leaves open) with a minimum-norm step; :func:`project` moves all of them to the
nearest zero in a weighted norm.
"""

from __future__ import annotations

import numpy as np

#: Newton iterations per solve before giving up.
NEWTON_MAX_ITER = 100
#: Backtracking halvings of the Newton step before declaring no progress.
LINE_SEARCH_MAX_HALVINGS = 30
#: Newton stops when every residual is below this (absolute, scaled by 1 + |x|).
SOLVE_TOL = 1e-14


def newton(residual, x, free, metric=None):
    """Damped minimum-norm Newton on the entries where ``free`` is True.

    Parameters
    ----------
    residual : callable x -> (F (k,), dF/dx (k, len(x)))
    x : ndarray
        The start; the entries where ``free`` is False are held fixed.
    free : ndarray of bool
    metric : ndarray, optional
        Positive definite weight of the minimum-norm step (identity when None).

    Returns
    -------
    (x, converged, reason) : the last iterate, whether it solves F = 0, why not.
    """
    x = x.copy()
    idx = np.flatnonzero(free)
    if metric is not None:
        W = metric[np.ix_(idx, idx)]
        try:
            L = np.linalg.cholesky(W)
        except np.linalg.LinAlgError:
            L = np.eye(len(idx))
    else:
        L = np.eye(len(idx))
    F, J = residual(x)
    if not np.all(np.isfinite(F)):
        return x, False, "the constraints are not finite at the starting values"
    for _ in range(NEWTON_MAX_ITER):
        if converged(F, x):
            return _polish(residual, x, F, idx, L), True, ""
        Jf = J[:, idx]
        if not np.all(np.isfinite(Jf)):
            return x, False, "the constraint Jacobian is not finite"
        # Minimum M-norm step: change of variables y = L^T dx.
        B = np.linalg.solve(L, Jf.T).T  # Jf L^{-T}
        y, *_ = np.linalg.lstsq(B, -F, rcond=None)
        dx = np.linalg.solve(L.T, y)
        if not np.any(dx):
            return x, False, "the constraint Jacobian is singular here"
        norm0 = F @ F
        step = 1.0
        for _ in range(LINE_SEARCH_MAX_HALVINGS):
            trial = x.copy()
            trial[idx] += step * dx
            F_new, J_new = residual(trial)
            if np.all(np.isfinite(F_new)) and F_new @ F_new < norm0:
                break
            step /= 2
        else:
            return x, False, "Newton made no progress (no real solution nearby, or a " \
                "singular constraint Jacobian)"
        x, F, J = trial, F_new, J_new
    if converged(F, x):
        return x, True, ""
    return x, False, f"Newton did not converge in {NEWTON_MAX_ITER} iterations"


def _polish(residual, x, F, idx, L):
    """One more Newton step from a converged x, kept when it lowers max |F|: the stopping
    test allows |F| ~ 1e-12, and one step of a quadratically converging Newton from
    there reaches rounding level (a completion then agrees with its closed form to ~1e-16
    instead of ~1e-13)."""
    if not max_abs(F):
        return x
    _, J = residual(x)
    B = np.linalg.solve(L, J[:, idx].T).T
    y, *_ = np.linalg.lstsq(B, -F, rcond=None)
    trial = x.copy()
    trial[idx] += np.linalg.solve(L.T, y)
    F_new, _ = residual(trial)
    return trial if np.all(np.isfinite(F_new)) and max_abs(F_new) < max_abs(F) else x


#: Gauss-Newton iterations of a projection (one is usually enough near the manifold).
PROJECTION_MAX_ITER = 50


def project(residual, x: np.ndarray, metric: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """Nearest zero of ``residual`` to x in the ``metric``-weighted norm.

    Solves min ||y - x||_W subject to F(y) = 0 by repeated linearization about the current
    iterate y_k while measuring the distance from x itself:
    y_{k+1} = x - W^{-1} J^T (J W^{-1} J^T)^+ (F(y_k) + J (x - y_k)), J = dF/dx(y_k).
    Its fixed points satisfy the optimality (KKT) conditions, so the result is the nearest
    point, not just some point on the manifold. A state already close to the manifold lands
    on it to rounding error in one or two iterations.

    Parameters
    ----------
    residual : callable x -> (F (k,), dF/dx (k, len(x)))
    x : ndarray
    metric : ndarray (len(x), len(x)), optional
        Positive definite weight W (the mass matrix); identity when None.

    Returns
    -------
    (x_projected, converged)
    """
    L = None
    if metric is not None:
        try:
            L = np.linalg.cholesky(metric)
        except np.linalg.LinAlgError:
            L = None
    x0 = np.array(x, dtype=float)
    y = x0.copy()
    F, J = residual(y)
    scale = 1.0 + max_abs(x0)
    for _ in range(PROJECTION_MAX_ITER):
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(J))):
            break
        B = J if L is None else np.linalg.solve(L, J.T).T
        target = F + J @ (x0 - y)
        w, *_ = np.linalg.lstsq(B, target, rcond=None)
        step = w if L is None else np.linalg.solve(L.T, w)
        y_new = x0 - step
        F_new, J_new = residual(y_new)
        moved = max_abs(y_new - y)
        y, F, J = y_new, F_new, J_new
        if moved <= 4 * np.finfo(float).eps * scale:
            break
    ok = bool(np.all(np.isfinite(F)) and max_abs(F) <= 1e-10 * scale)
    if not ok:  # far from the manifold or strongly curved: fall back to damped Newton
        y, ok, _ = newton(residual, x0, np.ones(len(x0), dtype=bool), metric)
    return y, ok


def converged(F, x) -> bool:
    """Whether the residuals F are zero to SOLVE_TOL (relative to 1 + |x|, times 100)."""
    return bool(max_abs(F) <= SOLVE_TOL * (1.0 + max_abs(x)) * 100)


def max_abs(F) -> float:
    """max |F| (0 for an empty F)."""
    return float(np.max(np.abs(F))) if len(F) else 0.0
