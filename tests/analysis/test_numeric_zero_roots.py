"""The zero-root test at a numerically located equilibrium is honest.

A point the numeric search found is known only to its equilibrium residual, so the
coefficients of Eq. (125) there carry an error of that order: the double zero root of a
quaternion body (the unit-norm direction) then comes out as lam ~ +-1e-9. Such a root lies
within the error bound the point's accuracy implies and must count as a zero root (the
critical case, which the energy theorems decide), never as a positive real root that
makes the point "conditionally unstable" against a Lagrange-Dirichlet proof of stability.
A positive root far above that bound must still make the point unstable.
"""

import sympy as sp

from cdyn.engine.analysis.stability import LAM, StabilityAnalysis
from cdyn.engine.analysis.verdicts import INCONCLUSIVE, UNSTABLE

#: The error put into the two trailing coefficients: what a point with residual ~1e-12
#: leaves there (the roots it makes are +-sqrt(1e-18) = +-1e-9).
NOISE = sp.Float("1e-18", 30)


def _analysis(n: int, m: int) -> StabilityAnalysis:
    """The per-point classification of a problem with n coordinates, m holonomic rows and
    no nonholonomic rows (verdict_at reads only these)."""
    a = StabilityAnalysis.__new__(StabilityAnalysis)
    a.n, a.h, a.u, a.m = n, m, 0, m
    a._coefficients = {}
    return a


def test_a_double_zero_root_blurred_to_plus_minus_1e_9_is_a_zero_root():
    # lam^2 (lam^2 + 4) with the constant coefficient perturbed: roots +-1e-9/2, +-2i. The
    # exact polynomial has the 2m = 2 zero roots and an imaginary pair: the critical case.
    poly = sp.expand(LAM**2 * (LAM**2 + 4) - NOISE * 4)
    blurred = _analysis(2, 1).verdict_at(poly, {})
    assert blurred.verdict == UNSTABLE  # without the accuracy: the wrong verdict
    point = _analysis(2, 1).verdict_at(poly, {}, accuracy=1e-12)
    assert point.zero_roots == 2
    assert point.verdict == INCONCLUSIVE
    assert sorted(abs(r) for r in point.nonzero_roots) == [2.0, 2.0]


def test_a_genuine_positive_root_far_above_the_bound_stays_unstable():
    # lam^2 (lam^2 - 0.01) blurred the same way: the root 0.1 is 1e8 times the zero roots'
    # spread and far above the bound of a point accurate to 1e-12.
    poly = sp.expand(LAM**2 * (LAM**2 - sp.Rational(1, 100)) - NOISE * 4)
    point = _analysis(2, 1).verdict_at(poly, {}, accuracy=1e-12)
    assert point.verdict == UNSTABLE
    assert point.zero_roots == 2
    assert abs(point.worst_root - 0.1) < 1e-12
