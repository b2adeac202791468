"""Conditional stability of equilibria: the paper's Main Result (Sec. 4), with its limits.

At an equilibrium (q*, 0) the characteristic polynomial is (Eq. 125)

    det[lam^2 M - lam dF/dq_dot - dF/dq],  F = M q_ddot,

which, since q_ddot = 0 there, equals det(M) det[lam^2 I - lam J_v - J_q] with J_q, J_v the
Jacobians of q_ddot (Eq. 5). It has at least 2m zero roots (Eq. 113). Verdicts:

- "conditionally unstable": a root with positive real part;
- "conditionally stable": 2(n - m) roots with negative real part and u > 0;
- "conditionally asymptotically stable": the same with u = 0;
- "inconclusive": no root in the right half-plane, but more than 2m zero roots or purely
  imaginary nonzero roots (the Lyapunov critical case of Remark 2).

Roots are computed from exact coefficients in 50-digit arithmetic (:mod:`.roots`: with
rational coefficients the multiplicities, the real roots and the roots on the imaginary
axis are exact); a real part
within :data:`IMAGINARY_AXIS_TOL` of zero counts as on the axis, so the verdict is
"inconclusive" rather than a guess. Along a continuum the parameter line is split where a
Hurwitz determinant or a coefficient of the nonzero factor changes sign (real roots found
exactly for polynomial coefficients) and each region is confirmed at a sample point.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from cdyn.engine.analysis import smoothness
from cdyn.engine.analysis.equilibria import EquilibriumProblem, EquilibriumSet
from cdyn.engine.analysis.roots import (
    ROOT_DIGITS,
    clustered,
    exact_root_groups,
    format_root,
    numeric_roots,
)
from cdyn.engine.analysis.verdicts import (
    ASYMPTOTIC,
    INCONCLUSIVE,
    SEVERITY,
    STABLE,
    STABLE_VERDICTS,
    UNSTABLE,
    VERDICTS,
)
from cdyn.engine.model.system import jacobian

#: |Re lambda| below this (relative to 1 + |lambda|) is taken as zero: on the imaginary axis.
IMAGINARY_AXIS_TOL = 1e-25
#: |lambda| below this is a zero root.
ZERO_ROOT_TOL = 1e-25
#: A numerically located point is known only to its residual (max |q_ddot(q*, 0)|,
#: |phi(q*)|, at least POINT_FLOOR), so Eq. (125)'s coefficients only to ZERO_ROOT_GROWTH
#: (coordinates' error -> Jacobians) times that times their scale. Trailing coefficients
#: within that bound are zero: a k-fold zero root perturbed by it moves to |lam| ~
#: (bound / |coefficient of lam^k|)^(1/k) (~1e-9 for a quaternion body's double zero root),
#: which no sign test of Re lam may read as a positive root.
ZERO_ROOT_GROWTH = 1e3
#: The smallest accuracy a numerically located point is credited with (double precision).
POINT_FLOOR = 2.0**-52
#: Breakpoints are reported to this many significant digits.
BOUNDARY_DIGITS = 15

LAM = sp.Symbol("lam")


#: Number of random points at which a set with several parameters is classified.
SAMPLE_POINTS = 20


@dataclass(frozen=True)
class Region:
    """A stretch (low, high) of a one-parameter set with one verdict (None: unbounded)."""

    parameter: str
    low: float | None
    high: float | None
    verdict: str


@dataclass(frozen=True)
class PointVerdict:
    """The Main Result at one point: the roots of Eq. (125) sorted by half-plane.

    Attributes
    ----------
    verdict : str
        One of :data:`~cdyn.engine.analysis.verdicts.VERDICTS`.
    zero_roots : int
        Multiplicity of the root 0.
    expected_zeros : int
        2m, the zero roots every equilibrium has (Eq. 113).
    nonzero_roots : tuple of complex
    stable_roots : int
        How many nonzero roots have negative real part.
    axis_roots : tuple of complex
        The nonzero roots on the imaginary axis.
    worst_root : complex or None
        The root of largest positive real part (None when there is none).
    u : int
        Number of nonholonomic constraints (it tells stable from asymptotically stable).
    exact_groups : tuple of (complex, int) or None
        The distinct roots with multiplicities (zero included) when the coefficients
        were rational (exact multiplicities); None otherwise (see :attr:`groups`).
    coefficients : tuple
        The polynomial's coefficients at the point without its zero roots (highest
        power first), for :attr:`groups`.
    """

    verdict: str
    zero_roots: int
    expected_zeros: int
    nonzero_roots: tuple[complex, ...]
    stable_roots: int
    axis_roots: tuple[complex, ...]
    worst_root: complex | None
    u: int
    exact_groups: tuple[tuple[complex, int], ...] | None = None
    coefficients: tuple = ()

    @property
    def groups(self) -> tuple[tuple[complex, int], ...]:
        """The distinct roots with their multiplicities, zero included (the zero root
        first): exact for rational coefficients, else clustered from 50-digit roots."""
        if self.exact_groups is not None:
            return self.exact_groups
        found = clustered([r for r in numeric_roots(list(self.coefficients), fast=False)
                           if abs(r) > ZERO_ROOT_TOL * (1 + abs(r))])
        return (((0j, self.zero_roots),) if self.zero_roots else ()) + tuple(found)

    def _multiplicity(self, root: complex) -> int:
        return next((k for r, k in self.groups if abs(r - root) <= 1e-8 * (1 + abs(r))), 1)

    @property
    def reason(self) -> str:
        """The reason text of the verdict (as printed and stored in the document)."""
        zeros = self.zero_roots
        if self.verdict == UNSTABLE:
            worst = next((r for r, _ in self.groups if abs(r - self.worst_root) <= 1e-8 * (
                1 + abs(r))), self.worst_root)
            return (f"root with positive real part "
                    f"({format_root(worst, self._multiplicity(worst))})")
        if self.verdict == STABLE:
            return (f"{self.stable_roots} roots with negative real part and {zeros} = 2m "
                    f"zero roots; u = {self.u}: motions nearby tend to an equilibrium on "
                    "the equilibrium manifold (not asymptotically)")
        if self.verdict == ASYMPTOTIC:
            return (f"{self.stable_roots} roots with negative real part and {zeros} = 2m "
                    "zero roots; u = 0")
        bits = []
        if zeros > self.expected_zeros:
            bits.append(f"{zeros} zero roots (more than 2m = {self.expected_zeros})")
        if self.axis_roots:
            distinct = [(r, k) for r, k in self.groups if r != 0 and r.real == 0] or [
                (r, 1) for r in self.axis_roots]
            shown = ", ".join(format_root(r, k) for r, k in distinct[:4])
            bits.append(f"{len(self.axis_roots)} purely imaginary root(s) ({shown})")
        return ("Lyapunov critical case (Remark 2): no root in the right half-plane but "
                + " and ".join(bits or ["too few stable roots"]))


@dataclass(frozen=True)
class StabilityResult:
    """The Main Result on one equilibrium set, with the linearization it came from.

    Attributes
    ----------
    polynomial : sympy.Expr
        Eq. (125), factored, in ``LAM`` and the set's parameter(s).
    zero_roots : int
        Zero-root multiplicity (generic, along a continuum).
    verdict : str
        One of :data:`~cdyn.engine.analysis.verdicts.VERDICTS`; the worst over the set.
    reason : str
        The reason text, made from the point verdicts and regions.
    nonzero_roots : tuple of complex
        The nonzero roots, for a set classified at one point (else empty).
    regions : tuple of Region
        The stretches of a one-parameter set (empty when not split).
    roots : tuple of (complex, int)
        The distinct roots with their multiplicities (zero included), for a set
        classified at one point (else empty).
    """

    polynomial: sp.Expr
    zero_roots: int
    verdict: str
    reason: str
    nonzero_roots: tuple[complex, ...] = ()
    regions: tuple[Region, ...] = ()
    roots: tuple[tuple[complex, int], ...] = ()


class StabilityAnalysis:
    """Jacobians of q_ddot at q_dot = 0, computed once per problem."""

    def __init__(self, problem: EquilibriumProblem):
        self.problem = problem
        system = problem.system
        spec = system.spec
        subs = spec.parameter_substitution()
        zero_v = {v: 0 for v in system.q_dot}
        acc = sp.Matrix([e.xreplace(subs) for e in system.acceleration])
        self.J_q = jacobian(sp.Matrix(problem.accel0), system.q)
        self.J_v = jacobian(acc, system.q_dot).xreplace(zero_v)
        self.M = system.M.xreplace(subs)
        self.n, self.h, self.u, self.m = system.n, system.h, system.u, system.m
        #: Why q_ddot has no derivative in q_dot at rest (None when it has one): then
        #: Eq. (125) does not exist and no set is decided by it.
        self.not_smooth = _not_smooth_at_rest(system, self.J_v)
        #: The coefficients in LAM of each polynomial asked about, expanded once.
        self._coefficients: dict = {}

    def polynomial(self, s: EquilibriumSet) -> sp.Expr:
        """Eq. (125) on the set (a polynomial in LAM, coefficients in the parameters)."""
        param = s.parametrization
        n = self.n
        Jq = self.J_q.xreplace(param).applyfunc(sp.cancel)
        Jv = self.J_v.xreplace(param).applyfunc(sp.cancel)
        M = self.M.xreplace(param)
        core = (LAM**2 * sp.eye(n) - LAM * Jv - Jq).det(method="berkowitz")
        detM = sp.cancel(M.det()) if not M == sp.eye(n) else sp.Integer(1)
        poly = sp.cancel(detM * core)
        if poly.has(sp.sin, sp.cos):  # along a circle: sin^2 + cos^2 = 1
            poly = sp.trigsimp(poly)
        return sp.factor(poly)

    def classify(self, s: EquilibriumSet) -> StabilityResult:
        if self.not_smooth is not None:
            return StabilityResult(sp.nan, 0, INCONCLUSIVE, NO_LINEARISATION + self.not_smooth)
        poly = self.polynomial(s)
        if smoothness.not_finite_at_rest([poly]):
            return StabilityResult(poly, 0, INCONCLUSIVE, NO_LINEARISATION + (
                "q_ddot is not differentiable at this equilibrium (an infinite derivative "
                "in q)"))
        params = list(s.parameters)
        if s.source == "numeric" and s.kind != "isolated":
            return StabilityResult(poly, _zero_multiplicity(poly), INCONCLUSIVE,
                                   "continuum found only numerically; classified at a sample "
                                   "point only: " + self.verdict_at(poly, {}).reason)
        if not params or not (poly.free_symbols - {LAM}):
            accuracy = self.point_accuracy(s) if s.source == "numeric" else None
            point = self.verdict_at(poly, {}, accuracy)
            return StabilityResult(poly, point.zero_roots, point.verdict, point.reason,
                                   point.nonzero_roots, (), point.groups)
        if len(params) == 1 and params[0] in poly.free_symbols:
            return self._along_line(s, poly, params[0])
        return self._sampled(s, poly, params)

    # --- one point ----------------------------------------------------------------------
    def point_accuracy(self, s: EquilibriumSet) -> float:
        """The equilibrium residual max(|q_ddot(q*, 0)|, |phi(q*)|) at the located point
        ``s`` (at least :data:`POINT_FLOOR`): how well its coordinates are known."""
        subs = self.problem.system.spec.parameter_substitution()
        exprs = list(self.problem.accel0) + [e.xreplace(subs) for e in self.problem.system.phi]
        residual = [abs(complex(sp.N(sp.sympify(e).xreplace(s.parametrization), ROOT_DIGITS)))
                    for e in exprs]
        return max([POINT_FLOOR, *residual])

    def verdict_at(self, poly: sp.Expr, values: dict,
                   accuracy: float | None = None) -> PointVerdict:
        """The Main Result at the point ``values`` (parameter -> number) of the set;
        ``accuracy``: a numeric point's residual (:data:`ZERO_ROOT_GROWTH`)."""
        if poly not in self._coefficients:
            # Expanded once per polynomial, then evaluated per point: expanding the factored
            # polynomial after each substitution cost ~0.1 s a point (hundreds of points
            # along the lines of Example 12).
            self._coefficients[poly] = [sp.expand(c) for c in
                                        sp.Poly(sp.expand(poly), LAM).all_coeffs()]
        coeffs = [c.xreplace(values) for c in self._coefficients[poly]]
        while len(coeffs) > 1 and coeffs[0] == 0:  # the degree at this point
            coeffs.pop(0)
        zeros = 0
        while len(coeffs) > 1 and _is_zero(coeffs[-1]):
            coeffs.pop()
            zeros += 1
        if accuracy is not None and len(coeffs) > 1:
            scale = max(abs(complex(sp.N(c, ROOT_DIGITS))) for c in coeffs)
            bound = ZERO_ROOT_GROWTH * max(accuracy, POINT_FLOOR) * scale
            while len(coeffs) > 1 and abs(complex(sp.N(coeffs[-1], ROOT_DIGITS))) <= bound:
                coeffs.pop()
                zeros += 1
        groups = exact_root_groups(coeffs)
        if groups is not None:  # exact multiplicities; real and axis parts exactly 0
            roots = [r for r, k in groups for _ in range(k)]
        else:
            roots = numeric_roots(coeffs)
        nonzero = [r for r in roots if abs(r) > ZERO_ROOT_TOL * (1 + abs(r))]
        zeros += len(roots) - len(nonzero)
        expected_zeros = 2 * self.m
        right = [r for r in nonzero if r.real > IMAGINARY_AXIS_TOL * (1 + abs(r))]
        axis = [r for r in nonzero if abs(r.real) <= IMAGINARY_AXIS_TOL * (1 + abs(r))]
        left = [r for r in nonzero if r.real < -IMAGINARY_AXIS_TOL * (1 + abs(r))]
        worst = max(right, key=lambda r: r.real) if right else None
        if right:
            verdict = UNSTABLE
        elif len(left) == 2 * (self.n - self.m) and zeros == expected_zeros:
            verdict = STABLE if self.u > 0 else ASYMPTOTIC
        else:
            verdict = INCONCLUSIVE
        exact = None
        if groups is not None:
            exact = tuple(((0j, zeros),) if zeros else ()) + tuple(
                (r, k) for r, k in groups if r != 0)
        return PointVerdict(verdict, zeros, expected_zeros, tuple(nonzero), len(left),
                            tuple(axis), worst, self.u, exact, tuple(coeffs))

    # --- several parameters: a random sample ----------------------------------------------
    def _sampled(self, s: EquilibriumSet, poly: sp.Expr, params: list) -> StabilityResult:
        rng = np.random.default_rng(0)
        reasons: dict[str, str] = {}
        for _ in range(SAMPLE_POINTS):
            values = {p: sp.Float(rng.uniform(*_sample_range(s.ranges.get(p))), 20)
                      for p in params}
            point = self.verdict_at(poly, values)
            if point.verdict not in reasons:  # the text (root groups) only once a verdict
                reasons[point.verdict] = point.reason
        worst = max(reasons, key=SEVERITY.get)
        reason = reasons[worst] if len(reasons) == 1 else (
            "verdict varies over the set (sampled): " + ", ".join(sorted(reasons)))
        return StabilityResult(poly, _zero_multiplicity(poly), worst, reason)

    # --- along a one-parameter continuum -----------------------------------------------------
    def _along_line(self, s: EquilibriumSet, poly: sp.Expr, param: sp.Symbol
                    ) -> StabilityResult:
        zeros_generic = _zero_multiplicity(poly)
        nonzero = sp.factor(sp.cancel(poly / LAM**zeros_generic))
        low, high = s.ranges.get(param, (None, None))
        breaks = sorted(b for b in _breakpoints(nonzero, param, low, high))
        edges = [low] + breaks + [high]
        reasons: dict[str, str] = {}

        def verdict_at(x: float) -> str:
            point = self.verdict_at(poly, {param: sp.Float(x, 30)})
            if point.verdict not in reasons:  # the text (root groups) only once a verdict
                reasons[point.verdict] = point.reason
            return point.verdict

        # Confirm each interval at several points; where two disagree (a boundary the
        # symbolic candidates missed), locate it by bisection.
        pieces: list[tuple[float | None, float | None, str]] = []
        for a, b in zip(edges, edges[1:], strict=False):
            xs = _samples(a, b)
            vs = [verdict_at(x) for x in xs]
            start = a
            for (x0, v0), (x1, v1) in zip(zip(xs, vs, strict=True), zip(xs[1:], vs[1:],
                                                                      strict=True), strict=False):
                if v0 != v1:
                    cut = _bisect(verdict_at, x0, x1, v0)
                    pieces.append((start, cut, v0))
                    start = cut
            pieces.append((start, b, vs[-1]))
        regions: list[Region] = []
        for a, b, verdict in pieces:
            if regions and regions[-1].verdict == verdict:
                regions[-1] = replace(regions[-1], high=b)
            else:
                regions.append(Region(str(param), a, b, verdict))
        worst = max((r.verdict for r in regions), key=SEVERITY.get)
        if len(regions) == 1:
            reason = reasons[worst]
        else:
            parts = [f"{r.verdict} for {str(param)} in ({_e(r.low, '-inf')}, "
                     f"{_e(r.high, 'inf')})" for r in regions]
            reason = "varies along the set: " + "; ".join(parts)
        return StabilityResult(poly, zeros_generic, worst, reason, (), tuple(regions))


#: The reason of a set where q_ddot has no derivative (the Main Result needs one).
NO_LINEARISATION = "no linearisation (Eq. 125 does not exist): "


def _not_smooth_at_rest(system, J_v: sp.Matrix) -> str | None:
    """Why dq_ddot/dq_dot is infinite or undefined at q_dot = 0 (e.g. a `dissipation`
    (x_dot**2)**(3/4), whose force is finite at rest but not differentiable there), naming
    the spec field; None when it is finite."""
    if not smoothness.not_finite_at_rest(list(J_v)):
        return None
    found = smoothness.rest_singularity(system, 1)
    if found is None:
        return "q_ddot is not differentiable in q_dot at rest (q_dot = 0)"
    field_name, shown = found
    return (f"the forces are not differentiable at rest (q_dot = 0): {field_name}: "
            f"{shown} is infinite or undefined at q_dot = 0")


def _is_zero(c) -> bool:
    return c == 0 or (c.is_number and abs(complex(sp.N(c, ROOT_DIGITS))) < 1e-40)


def _zero_multiplicity(poly: sp.Expr) -> int:
    p = sp.Poly(sp.expand(poly), LAM)
    k = 0
    for c in reversed(p.all_coeffs()):
        if sp.simplify(c) == 0:
            k += 1
        else:
            break
    return k


def hurwitz_determinants(coeffs: list) -> list:
    """Leading principal minors of the Hurwitz matrix of a0 lam^d + a1 lam^(d-1) + ... + ad."""
    d = len(coeffs) - 1

    def a(k):
        return coeffs[k] if 0 <= k <= d else 0

    H = sp.Matrix(d, d, lambda i, j: a(2 * (j + 1) - (i + 1)))
    return [sp.factor(sp.cancel(H[:k, :k].det(method="berkowitz"))) for k in range(1, d + 1)]


def _breakpoints(nonzero: sp.Expr, param: sp.Symbol, low, high) -> set[float]:
    """Parameter values where the nonzero factor's Hurwitz conditions can change."""
    p = sp.Poly(sp.expand(sp.numer(sp.together(nonzero))), LAM)
    coeffs = [sp.cancel(c) for c in p.all_coeffs()]
    candidates = list(coeffs) + hurwitz_determinants(coeffs)
    if len(coeffs) > 2:
        # Roots can leave the left half-plane through a collision (an even polynomial's
        # Hurwitz minors vanish identically; Example 11's boundary 16.071 is such a point).
        candidates.append(sp.discriminant(p.as_expr(), LAM))
    denominator = sp.denom(sp.together(nonzero))
    candidates.append(denominator)
    points: set[float] = set()
    for expr in candidates:
        for part in (sp.numer(sp.together(expr)), sp.denom(sp.together(expr))):
            points |= _real_zeros(part, param, low, high)
    return points


def _real_zeros(expr: sp.Expr, param: sp.Symbol, low, high) -> set[float]:
    expr = sp.expand(expr)
    if param not in expr.free_symbols:
        return set()
    out: set[float] = set()
    if expr.is_polynomial(param):
        try:
            roots = [float(sp.N(r, BOUNDARY_DIGITS + 5))
                     for r in sp.Poly(expr, param).real_roots()]
        except (NotImplementedError, sp.PolynomialError, sp.DomainError):
            # Coefficients over a transcendental domain (e.g. sin(1)): numeric roots.
            roots = [complex(r) for r in sp.Poly(expr, param).nroots(n=BOUNDARY_DIGITS + 5)]
            roots = [r.real for r in roots if abs(r.imag) < 1e-12 * (1 + abs(r))]
        for value in roots:
            if (low is None or value > low) and (high is None or value < high):
                out.add(_round(value))
        return out
    # Not polynomial (e.g. trig in an angle): scan for sign changes and refine.
    from scipy.optimize import brentq

    f = sp.lambdify(param, expr, modules="numpy")
    a, b = _sample_range((low, high))
    xs = np.linspace(a, b, 4001)
    with np.errstate(all="ignore"):
        ys = np.asarray(f(xs), dtype=float) * np.ones_like(xs)
    for x0, x1, y0, y1 in zip(xs, xs[1:], ys, ys[1:], strict=False):
        if np.isfinite(y0) and np.isfinite(y1) and y0 * y1 < 0:
            # The scalar evaluation brentq makes can round to the same sign at both ends
            # where the vectorised one did not (a value at rounding level, as along a
            # quaternion body's circle of rest orientations): no zero to refine there.
            f0, f1 = float(f(x0)), float(f(x1))
            if f0 == 0 or f1 == 0:
                out.add(_round(x0 if f0 == 0 else x1))
            elif f0 * f1 < 0:
                out.add(_round(brentq(lambda x: float(f(x)), x0, x1, xtol=1e-15)))
    return out


def _round(x: float) -> float:
    return float(f"{x:.{BOUNDARY_DIGITS}g}")


def _samples(a, b) -> list[float]:
    """Points inside (a, b) at which an interval's verdict is confirmed."""
    if a is not None and b is not None:
        return [a + (b - a) * f for f in (0.05, 0.25, 0.5, 0.75, 0.95)]
    if a is None and b is None:
        return [-1e3, -10.0, -1.0, 0.5, 1.0, 10.0, 1e3]
    if a is None:
        return [b - d for d in (1e3, 100.0, 10.0, 1.0, 0.01 * max(1.0, abs(b)))]
    return [a + d for d in (0.01 * max(1.0, abs(a)), 1.0, 10.0, 100.0, 1e3)]


def _bisect(verdict_at, x0: float, x1: float, v0: str) -> float:
    for _ in range(60):
        mid = (x0 + x1) / 2
        if verdict_at(mid) == v0:
            x0 = mid
        else:
            x1 = mid
        if abs(x1 - x0) <= 1e-13 * (1 + abs(x0)):
            break
    return _round((x0 + x1) / 2)


def _sample(a, b) -> float:
    if a is None and b is None:
        return 0.5
    if a is None:
        return b - max(1.0, abs(b))
    if b is None:
        return a + max(1.0, abs(a))
    return (a + b) / 2


def _sample_range(r) -> tuple[float, float]:
    low, high = r if r else (None, None)
    return (-10.0 if low is None else low, 10.0 if high is None else high)


def _e(x, infinite: str) -> str:
    return infinite if x is None else f"{x:.10g}"


__all__ = ["ASYMPTOTIC", "INCONCLUSIVE", "SEVERITY", "STABLE", "STABLE_VERDICTS", "UNSTABLE",
           "VERDICTS", "PointVerdict", "Region", "StabilityAnalysis", "StabilityResult"]
