"""Pseudo-arclength continuation of one branch of F(y) = 0, y = (q, lam, p).

Predictor y + h tau along the unit tangent tau (the null vector of dF/dy, oriented like the
previous one), corrector Newton on [F(y); tau . (y - y_pred)] = 0 (Keller's pseudo-arclength
condition). The arclength weighs q and p only: the multipliers follow from (q, p) at a
regular point, and their scale (a weight m*g) would otherwise set the step in p. The step
h adapts: it grows after an easy corrector, shrinks after a hard one, and is halved after a
failure or a turn of the tangent by more than :data:`MAX_TURN`. A branch ends at the
parameter range's limits (the end point solved at the limit itself), when it closes on
itself, or after ``max_points``.

A continuum of equilibria at fixed p (dF/d(q, lam) of rank N - d) is followed through one
representative point: d pinning rows hold the point's components along the continuum's
directions at the start fixed (``pins``). Where the equations are dependent too (more rows
than unknowns), the Newton and tangent systems are solved in least squares.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Corrector: converged when the Newton step is below this (relative to 1 + |y|).
NEWTON_TOL = 1e-12
#: Corrector: a point whose residual max |F| exceeds this is no point of the branch.
RESIDUAL_TOL = 1e-9
#: Corrector: at most this many Newton iterations.
NEWTON_ITERATIONS = 12
#: Cosine of the largest turn of the tangent in one step (larger turns: step halved).
MAX_TURN = 0.95
#: Step growth after a corrector of at most EASY iterations, shrink after HARD or more.
GROWTH, SHRINK, EASY, HARD = 1.5, 0.7, 3, 7


@dataclass
class Branch:
    """A traced branch: points y (N + 1,) and unit tangents, in arclength order."""

    ys: list[np.ndarray] = field(default_factory=list)
    taus: list[np.ndarray] = field(default_factory=list)
    origin: str = "start"
    end: str = ""


class Tracer:
    """Predictor-corrector continuation of F(y) = 0 for one model.

    Parameters
    ----------
    model : ContinuationModel
    low, high : float
        The parameter range.
    max_step, min_step : float
        Bounds of the arclength step.
    max_points : int
    """

    def __init__(self, model, low: float, high: float, max_step: float, min_step: float,
                 max_points: int):
        self.model = model
        self.low, self.high = low, high
        self.max_step, self.min_step, self.max_points = max_step, min_step, max_points
        n, N = model.n, model.N
        #: The arclength weights: 1 on q and p, 0 on the multipliers.
        self.w = np.concatenate([np.ones(n), np.zeros(N - n), [1.0]])
        self.pins = np.zeros((0, N + 1))
        self.pin_values = np.zeros(0)

    # --- the augmented system ---------------------------------------------------------------
    def G(self, y: np.ndarray) -> np.ndarray:
        """[F; pins (y - pinned)], shape (N,)."""
        return np.concatenate([self.model.F(y), self.pins @ y - self.pin_values])

    def dG(self, y: np.ndarray) -> np.ndarray:
        """dG/dy, shape (N, N + 1)."""
        return np.vstack([self.model.J(y), self.pins])

    def set_pins(self, y: np.ndarray) -> int:
        """Pin the directions of a continuum at y (the null space of dF/d(q, lam) beyond
        the one of a regular point); returns their number d."""
        Jx = self.model.J(y)[:, :-1]
        _, s, vh = np.linalg.svd(Jx)
        rank = int(np.sum(s > 1e-9 * max(s[0] if len(s) else 0.0, 1.0)))
        d = self.model.N - rank
        null = vh[rank:]
        self.pins = np.hstack([null, np.zeros((d, 1))])
        self.pin_values = self.pins @ y
        return d

    def tangent(self, y: np.ndarray, previous: np.ndarray) -> np.ndarray | None:
        """The unit tangent at y oriented like ``previous`` (None where singular)."""
        A = np.vstack([self.dG(y), self.w * previous])
        rhs = np.zeros(A.shape[0])
        rhs[-1] = 1.0
        try:
            tau = _solve(A, rhs)
        except np.linalg.LinAlgError:
            return None
        norm = np.sqrt(np.sum(self.w * tau * tau))
        if not np.isfinite(norm) or norm == 0:
            return None
        return tau / norm

    def correct(self, y_pred: np.ndarray, direction: np.ndarray, y_fixed: np.ndarray | None
                = None, offset: float = 0.0) -> tuple[np.ndarray | None, int]:
        """Newton on [G(y); direction . (y - y_fixed) - offset] from y_pred (``y_fixed``
        defaults to y_pred, offset 0: the hyperplane through the prediction)."""
        base = y_pred if y_fixed is None else y_fixed
        wd = self.w * direction
        y = y_pred.copy()
        for k in range(1, NEWTON_ITERATIONS + 1):
            r = np.concatenate([self.G(y), [wd @ (y - base) - offset]])
            A = np.vstack([self.dG(y), wd])
            try:
                dy = _solve(A, -r)
            except np.linalg.LinAlgError:
                return None, k
            if not np.all(np.isfinite(dy)):
                return None, k
            y = y + dy
            if np.max(np.abs(dy)) <= NEWTON_TOL * (1 + np.max(np.abs(y))):
                res = np.max(np.abs(self.model.F(y)), initial=0.0)
                return (y, k) if res <= RESIDUAL_TOL * (1 + np.max(np.abs(y))) else (None, k)
        return None, NEWTON_ITERATIONS

    def solve_at(self, y: np.ndarray, p: float) -> np.ndarray | None:
        """Newton on G with the parameter held at p, from y."""
        e = np.zeros(len(y))
        e[-1] = 1.0
        start = y.copy()
        start[-1] = p
        found, _ = self.correct(start, e / self.w[-1], start, 0.0)
        return found

    # --- one branch ---------------------------------------------------------------------------
    def trace(self, y0: np.ndarray, tau0: np.ndarray, origin: str) -> Branch:
        """Follow the branch from y0 in the direction tau0 to an end."""
        branch = Branch([y0], [tau0], origin)
        h = self.max_step / 8
        y, tau = y0, tau0
        while len(branch.ys) < self.max_points:
            y_new, iterations = self.correct(y + h * tau, tau)
            tau_new = self.tangent(y_new, tau) if y_new is not None else None
            if y_new is None or tau_new is None or (
                    np.sum(self.w * tau * tau_new) < MAX_TURN and h > self.min_step):
                h /= 2
                if h < self.min_step:
                    branch.end = "step below the minimum (a singular point?)"
                    return branch
                continue
            p_new = y_new[-1]
            if p_new < self.low or p_new > self.high:
                limit = self.high if p_new > self.high else self.low
                end = self._end_at(y, y_new, limit)
                if end is not None:
                    branch.ys.append(end)
                    branch.taus.append(self.tangent(end, tau) if
                                       self.tangent(end, tau) is not None else tau_new)
                branch.end = "range limit"
                return branch
            branch.ys.append(y_new)
            branch.taus.append(tau_new)
            if len(branch.ys) > 8 and np.sqrt(np.sum(self.w * (y_new - y0) ** 2)) < h / 2:
                branch.end = "closed loop"
                return branch
            y, tau = y_new, tau_new
            if iterations <= EASY:
                h = min(h * GROWTH, self.max_step)
            elif iterations >= HARD:
                h = max(h * SHRINK, self.min_step)
        branch.end = "maximum number of points"
        return branch

    def _end_at(self, y: np.ndarray, y_new: np.ndarray, limit: float) -> np.ndarray | None:
        """The branch's point at p = limit, between y and y_new."""
        t = (limit - y[-1]) / (y_new[-1] - y[-1])
        return self.solve_at(y + t * (y_new - y), limit)

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """The weighted distance of two points (q and p)."""
        return float(np.sqrt(np.sum(self.w * (a - b) ** 2)))

    def on_branch(self, y: np.ndarray, branch: Branch, tol: float) -> bool:
        """Whether y lies within tol of the branch's polygon."""
        pts = np.array(branch.ys) * self.w
        x = y * self.w
        if len(pts) == 1:
            return float(np.linalg.norm(pts[0] - x)) <= tol
        a, b = pts[:-1], pts[1:]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", x - a, ab) / np.maximum(
            np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        nearest = a + t[:, None] * ab
        return float(np.min(np.linalg.norm(nearest - x, axis=1))) <= tol


def _solve(A: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """A x = rhs: directly for a square A; in least squares where the equations of a
    continuum are dependent (more rows than unknowns, of full column rank on the branch)."""
    if A.shape[0] == A.shape[1]:
        return np.linalg.solve(A, rhs)
    return np.linalg.lstsq(A, rhs, rcond=1e-12)[0]
