"""Multi-start least squares with every start at once: the numeric search for equilibria.

The search runs a local least-squares solve of F(q) = 0 from a few hundred starts in a box.
One scipy solver run per start cost most of `cdyn equilibria`: its Python overhead per
iteration (~1 ms) times 200 iterations times 201 starts, since a start that finds no root,
or that converges to a multiple root such as the x2**6 factor of Example 3 (Gauss-Newton
converges only linearly there), uses its whole budget: 8 s for a system without
equilibria, over a minute for Example 3. Here one Levenberg-Marquardt iteration advances
all the starts still running, with the residual evaluated on arrays (shape (S, n)), its
Jacobian by central differences on the same arrays, and the S damped normal equations
solved as one stack.

Each start is the same local method as before (a damped Gauss-Newton step, kept inside
the box, accepted when it lowers |F|^2); which roots are accepted and how they are merged
is decided by the caller (:func:`~cdyn.engine.analysis.equilibria.numeric_roots`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import sympy as sp

#: Iterations of every start (the per-start solver had 200 function evaluations).
MAX_ITERATIONS = 200
#: A start stops when its accepted step is below this (relative to 1 + |q|).
STEP_TOL = 1e-15
#: First damping, and its factors after an accepted / a rejected step (Marquardt's rule).
MU0, MU_DOWN, MU_UP = 1e-3, 1.0 / 3.0, 4.0
#: A start whose damping grew beyond this makes no more progress (a minimum of |F|^2 that
#: is no root, or a residual that is not finite around it).
MU_MAX = 1e20
#: Relative step of the central differences: eps**(1/3), the step of least total error.
FD_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)


def batch_residual(exprs: list, q: list) -> Callable:
    """F evaluated at many points at once: (S, n) array of points -> (S, k) residuals."""
    f = sp.lambdify([q], list(exprs), modules="numpy", cse=True, dummify=True)

    def F(X: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            values = f(X.T)
            return np.stack([_column(v, len(X)) for v in values], axis=1)

    return F


def jacobian_fd(F: Callable, X: np.ndarray) -> np.ndarray:
    """The Jacobians of F at the rows of X by central differences, shape (S, k, n).

    Differences, not the lambdified derivative: the analytic Jacobian of a rational q_ddot
    costs ~60 F evaluations to evaluate (and seconds to lambdify), and LM needs only a
    Jacobian good to ~1e-10 (the residual itself decides when a root is found)."""
    S, n = X.shape
    h = FD_STEP * (1.0 + np.abs(X))  # (S, n)
    shifts = np.einsum("sj,jk->sjk", h, np.eye(n))  # (S, n, n): row j shifts q_j
    points = np.concatenate([(X[:, None, :] + shifts).reshape(S * n, n),
                             (X[:, None, :] - shifts).reshape(S * n, n)])
    values = F(points).reshape(2, S, n, -1)
    return np.transpose((values[0] - values[1]) / (2.0 * h[:, :, None]), (0, 2, 1))


def _column(value, size: int) -> np.ndarray:
    """One entry evaluated on S points as a float column (a constant entry is a scalar)."""
    out = np.asarray(value)
    if np.iscomplexobj(out):  # a root of a negative number: no real value there
        out = np.where(np.abs(out.imag) > 0, np.nan, out.real)
    return np.broadcast_to(out.astype(float), (size,))


def least_squares_all(F: Callable, X0: np.ndarray, lo: np.ndarray,
                      hi: np.ndarray, max_iterations: int = MAX_ITERATIONS) -> np.ndarray:
    """Levenberg-Marquardt on |F(q)|^2 from every row of ``X0`` at once, inside [lo, hi].

    Parameters
    ----------
    F : callable
        As returned by :func:`batch_residual`.
    X0 : ndarray, shape (S, n)
        The starts.
    lo, hi : ndarray, shape (n,)
        The box (steps are clipped into it).

    Returns
    -------
    ndarray, shape (S, n)
        Where each start ended (the caller tests the residual there).
    """
    X = np.clip(np.array(X0, dtype=float), lo, hi)
    S, n = X.shape
    f = F(X)
    cost = np.sum(f**2, axis=1)
    mu = np.full(S, MU0)
    active = np.isfinite(cost) & (cost > 0)
    eye = np.eye(n)
    for _ in range(max_iterations):
        idx = np.flatnonzero(active)
        if not len(idx):
            break
        Xa, fa = X[idx], f[idx]
        Ja = jacobian_fd(F, Xa)
        Ja = np.where(np.isfinite(Ja), Ja, 0.0)
        g = np.einsum("ski,sk->si", Ja, fa)
        H = np.einsum("ski,skj->sij", Ja, Ja)
        diag = np.einsum("sii->si", H)
        # Marquardt's scaling (damping along each coordinate by its own curvature), with a
        # floor so that a coordinate absent from F keeps the system regular.
        floor = 1e-14 * (1.0 + diag.max(axis=1, initial=0.0))
        A = H + (mu[idx, None] * (diag + floor[:, None]))[:, :, None] * eye
        dx = -_solve_stack(A, g)
        Xn = np.clip(Xa + dx, lo, hi)
        fn = F(Xn)
        cn = np.sum(fn**2, axis=1)
        better = np.isfinite(cn) & (cn < cost[idx])
        step = np.linalg.norm(Xn - Xa, axis=1)
        take = idx[better]
        X[take], f[take], cost[take] = Xn[better], fn[better], cn[better]
        mu[take] *= MU_DOWN
        mu[idx[~better]] *= MU_UP
        converged = better & (step <= STEP_TOL * (1.0 + np.linalg.norm(Xa, axis=1)))
        stalled = ~better & (mu[idx] > MU_MAX)
        active[idx[converged | stalled | (cost[idx] == 0)]] = False
    return X


def _solve_stack(A: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Solve A[s] x[s] = g[s] for every s (least squares for a singular or non-finite one)."""
    try:
        return np.linalg.solve(A, g[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.zeros_like(g)
        for s in range(len(A)):
            if np.all(np.isfinite(A[s])) and np.all(np.isfinite(g[s])):
                out[s] = np.linalg.lstsq(A[s], g[s], rcond=None)[0]
        return out


def pointwise_residual(exprs: list, q: list) -> tuple:
    """(F, dF/dq) at one point, lambdified one by one (for the scipy search)."""
    f = sp.lambdify([q], exprs, modules="numpy", cse=True, dummify=True)
    jac = sp.lambdify([q], sp.Matrix(exprs).jacobian(q), modules="numpy", cse=True,
                      dummify=True)

    def fun(x):
        with np.errstate(all="ignore"):
            return np.asarray(f(x), dtype=float).ravel()

    def fjac(x):
        with np.errstate(all="ignore"):
            return np.asarray(jac(x), dtype=float).reshape(len(exprs), len(q))

    return fun, fjac


def least_squares_from(fun, fjac, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray
                        ) -> np.ndarray | None:
    """One start of the search by scipy (for a residual that numpy cannot evaluate on
    arrays of points)."""
    from scipy.optimize import least_squares

    try:
        return least_squares(fun, x0, jac=fjac, bounds=(lo - 1e-9, hi + 1e-9), xtol=1e-15,
                             ftol=1e-15, gtol=1e-15, max_nfev=200).x
    except (ValueError, np.linalg.LinAlgError):
        return None
