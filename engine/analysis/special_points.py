"""Along a branch: the numeric verdict of each point, and the special points between two
points, located to :data:`LOCATE_TOL` in the arclength (far below 1e-8 in the parameter).

The verdict is the Main Result's (:mod:`.stability`) on the roots of Eq. (125) computed in
double precision from the reduced pencil (:meth:`ContinuationModel.eigenvalues`):
a root with Re > :data:`AXIS_TOL` (1 + |lam|) is in the right half-plane ("conditionally
unstable"); 2(n - m) roots to the left and 2m zero roots give "conditionally
(asymptotically) stable"; otherwise the linearisation is critical and, where the
Lagrange-Dirichlet hypotheses hold (checked symbolically once: catastatic constraints, a
potential V - T0, no other forces, no nonholonomic constraints), a positive definite
Hessian of the amended potential on the tangent space proves "conditionally stable", else
"inconclusive". At a degenerate point (a fold, a branch point) the symbolic path may still
prove a strict minimum from higher-order terms; the numeric one says "inconclusive" there.

Test functions between consecutive points y0, y1 (tangents tau0, tau1):

- fold: the p-component of the tangent changes sign;
- branch point: det [dG/dy; tau0^T] changes sign without a fold;
- hopf (damped system): the product of Re lam over the complex roots with Im lam > 0
  changes sign;
- flutter (undamped system): the number of complex roots off the imaginary axis changes,
  located by bisection;
- verdict change: the verdict differs, located by bisection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from cdyn.engine.analysis.verdicts import ASYMPTOTIC, INCONCLUSIVE, STABLE, UNSTABLE

#: |Re lam| below this (relative to 1 + |lam|) is on the imaginary axis.
AXIS_TOL = 1e-12
#: Flutter: |Re lam| above this (relative to 1 + |lam|) is off the axis. Double precision
#: puts a double root iw within ~1e-8 |lam| of its place, so the pairs that are about to
#: merge would otherwise leave the axis early (Re grows like sqrt(p - p*): the located
#: parameter is off by ~FLUTTER_AXIS_TOL**2).
FLUTTER_AXIS_TOL = 1e-7
#: |lam| below this (relative to 1 + the largest |lam|) is a zero root.
ZERO_TOL = 1e-7
#: |Im lam| below this (relative to 1 + |lam|) is a real root.
REAL_TOL = 1e-9
#: Special points are located to this arclength (relative to the step).
LOCATE_TOL = 1e-13
#: The smallest singular value of dG/dy (N x (N + 1)) below this (relative to the largest,
#: at least 1) at a turning point: rank N - 1, another branch crosses there.
RANK_TOL = 1e-6
#: Bisection steps of a located event (each halves the bracket).
BISECTIONS = 80
#: A switched branch starts this far from the branch point (relative to the largest step).
SWITCH_OFFSET = 0.02
#: A Lagrange-Dirichlet Hessian is positive definite when its smallest eigenvalue exceeds
#: this (relative to 1 + its largest |eigenvalue|).
HESSIAN_TOL = 1e-12


@dataclass
class PointData:
    """What is reported at one point of a branch."""

    y: np.ndarray
    tau: np.ndarray
    roots: np.ndarray  # (2n,) complex
    verdict: str
    det: float
    hopf: float
    off_axis: int


def classify_roots(model, y: np.ndarray, roots: np.ndarray) -> str:
    """The numeric verdict at y from the roots of Eq. (125) (see the module docstring)."""
    scale = 1.0 + (np.max(np.abs(roots)) if len(roots) else 0.0)
    zero = np.abs(roots) <= ZERO_TOL * scale
    nonzero = roots[~zero]
    tol = AXIS_TOL * (1 + np.abs(nonzero))
    right = int(np.sum(nonzero.real > tol))
    left = int(np.sum(nonzero.real < -tol))
    n, m = model.n, model.h + model.u
    if right:
        return UNSTABLE
    if left == 2 * (n - m) and int(np.sum(zero)) == 2 * m:
        return STABLE if model.u else ASYMPTOTIC
    H = model.amended_hessian(y)
    if H is not None and H.size:
        ev = np.linalg.eigvalsh((H + H.T) / 2)
        if ev[0] > HESSIAN_TOL * (1 + np.max(np.abs(ev))):
            return STABLE
    return INCONCLUSIVE


def point_data(tracer, y: np.ndarray, tau: np.ndarray) -> PointData:
    """The roots, verdict and Hopf and flutter test values at y (``det`` is set per pair
    of points, with one bordering row: :func:`_det`)."""
    model = tracer.model
    roots = model.eigenvalues(y)
    return PointData(y, tau, roots, classify_roots(model, y, roots), 0.0, _hopf(roots),
                     _off_axis(roots))


def _det(tracer, y: np.ndarray, orient: np.ndarray) -> float:
    """det [dG/dy; w tau^T], the branch-point test function (1 where dG/dy has dependent
    rows, a continuum's: no branch points are detected on it)."""
    A = np.vstack([tracer.dG(y), tracer.w * orient])
    return float(np.linalg.det(A)) if A.shape[0] == A.shape[1] else 1.0


def _complex_upper(roots: np.ndarray) -> np.ndarray:
    return roots[roots.imag > REAL_TOL * (1 + np.abs(roots))]


def _hopf(roots: np.ndarray) -> float:
    upper = _complex_upper(roots)
    return float(np.prod(upper.real)) if len(upper) else 1.0


def _off_axis(roots: np.ndarray) -> int:
    upper = _complex_upper(roots)
    return int(np.sum(np.abs(upper.real) > FLUTTER_AXIS_TOL * (1 + np.abs(upper))))


@dataclass
class Special:
    """A located special point."""

    kind: str  # fold, branch_point, hopf, flutter
    y: np.ndarray
    frequency: float | None
    tau: np.ndarray | None = None


class Locator:
    """Locates events between two consecutive points of a branch."""

    def __init__(self, tracer):
        self.tracer = tracer

    def _point(self, a: PointData, s: float) -> np.ndarray | None:
        """The branch's point at arclength s past a (the hyperplane tau_a . (y - y_a) = s).
        Exactly at a branch point the corrector's matrix is singular (it is the test
        function): there the point just beside it stands in."""
        for t in (s, s * (1 - 1e-12), s * (1 + 1e-12)):
            y, _ = self.tracer.correct(a.y + t * a.tau, a.tau, a.y, t)
            if y is not None:
                return y
        return None

    def _span(self, a: PointData, b: PointData) -> float:
        return float(np.sum(self.tracer.w * a.tau * (b.y - a.y)))

    def _root(self, a: PointData, b: PointData, g) -> np.ndarray | None:
        """The point where the scalar g(y) changes sign between a and b (Brent in s)."""
        s1 = self._span(a, b)

        def f(s):
            y = a.y if s == 0 else (b.y if s == s1 else self._point(a, s))
            if y is None:
                raise _Lost
            return g(y)

        try:
            s = brentq(f, 0.0, s1, xtol=LOCATE_TOL * max(abs(s1), 1e-300), rtol=1e-15,
                       maxiter=200)
        except (_Lost, ValueError):
            return None
        return self._point(a, s)

    def _bisect(self, a: PointData, b: PointData, same_as_a) -> np.ndarray | None:
        """The boundary between the points where ``same_as_a(y)`` holds and those where it
        does not (bisection in s). Where the corrector fails (its matrix is singular where
        two branches cross) the boundary is taken to be there: the crossing is the only
        singular point of a regular bracket. None when no point of the branch is found
        at the boundary."""
        lo, hi = 0.0, self._span(a, b)
        y_hi = b.y
        for _ in range(BISECTIONS):
            mid = (lo + hi) / 2
            y = self._point(a, mid)
            if y is not None and same_as_a(y):
                lo = mid
            else:
                hi, y_hi = mid, y
            if abs(hi - lo) <= LOCATE_TOL * abs(self._span(a, b)):
                break
        if y_hi is None:
            y_hi = self._point(a, hi)
        return y_hi

    def events(self, a: PointData, b: PointData, damped: bool) -> list[Special]:
        """The special points between a and b."""
        tracer, model = self.tracer, self.tracer.model
        out: list[Special] = []
        fold = a.tau[-1] * b.tau[-1] < 0
        if fold:
            def same_side(y):
                t = tracer.tangent(y, a.tau)
                return t is not None and t[-1] * a.tau[-1] > 0
            y = self._bisect(a, b, same_side)
            if y is not None:
                # A turn where dG/dy has a two-dimensional null space is where another
                # branch crosses (a pitchfork seen from its side branch): a branch point.
                sv = np.linalg.svd(tracer.dG(y), compute_uv=False)
                crossing = len(sv) and sv[-1] <= RANK_TOL * max(sv[0], 1.0)
                out.append(Special("branch_point" if crossing else "fold", y, None,
                                   a.tau if crossing else None))
        elif a.det * b.det < 0:
            y = self._root(a, b, lambda y: _det(tracer, y, a.tau))
            if y is not None:
                out.append(Special("branch_point", y, None, a.tau))
        if damped and a.hopf * b.hopf < 0 and len(_complex_upper(a.roots)) == len(
                _complex_upper(b.roots)):
            y = self._root(a, b, lambda y: _hopf(model.eigenvalues(y)))
            if y is not None:
                upper = _complex_upper(model.eigenvalues(y))
                if len(upper):
                    k = int(np.argmin(np.abs(upper.real)))
                    out.append(Special("hopf", y, float(abs(upper[k].imag))))
        if not damped and a.off_axis != b.off_axis:
            y = self._bisect(a, b, lambda y: _off_axis(model.eigenvalues(y)) == a.off_axis)
            if y is not None:
                roots = model.eigenvalues(y)
                upper = _complex_upper(roots)
                before = b if a.off_axis > b.off_axis else a  # the side with more on the axis
                if len(upper):
                    k = int(np.argmin(np.abs(upper.real)))
                    freq = float(abs(upper[k].imag))
                else:
                    freq = float(np.max(np.abs(before.roots.imag)))
                out.append(Special("flutter", y, freq))
        return out

    def verdict_changes(self, a: PointData, b: PointData) -> list[tuple[np.ndarray, str]]:
        """Every point between a and b where the verdict changes, with the verdict past it
        (a change through "inconclusive" at a degenerate point is two changes)."""
        model = self.tracer.model
        out: list[tuple[np.ndarray, str]] = []
        start = a
        for _ in range(4):
            y = self._bisect(start, b, lambda y, v=start.verdict: classify_roots(
                model, y, model.eigenvalues(y)) == v)
            if y is None:
                break
            roots = model.eigenvalues(y)
            verdict = classify_roots(model, y, roots)
            out.append((y, verdict))
            if verdict == b.verdict or self._span(start, b) <= 0:
                break
            tau = self.tracer.tangent(y, start.tau)
            if tau is None:
                break
            start = PointData(y, tau, roots, verdict, 0.0, 0.0, 0)
        return out

    def switch(self, special: Special) -> list[tuple[np.ndarray, np.ndarray]]:
        """Starting points and directions of the branches through a branch point other
        than the one it was found on: along the second null vector of dG/dy, both ways."""
        tracer = self.tracer
        y = special.y
        _, _, vh = np.linalg.svd(tracer.dG(y))
        null = vh[-2:]  # the two-dimensional null space at a simple branch point
        t = special.tau * tracer.w
        t = t / np.linalg.norm(t)
        nu = null[0] - (null[0] @ t) * t
        other = null[1] - (null[1] @ t) * t
        nu = nu if np.linalg.norm(nu) >= np.linalg.norm(other) else other
        nu = nu / np.sqrt(np.sum(tracer.w * nu * nu))
        eps = SWITCH_OFFSET * tracer.max_step
        starts = []
        for sign in (1.0, -1.0):
            y1, _ = tracer.correct(y + sign * eps * nu, sign * nu, y, eps)
            if y1 is None:
                continue
            tau1 = tracer.tangent(y1, sign * nu)
            if tau1 is not None:
                starts.append((y1, tau1))
        return starts


class _Lost(Exception):
    """The corrector failed inside a bracket."""
