"""Roots of the characteristic polynomial at a point, with their multiplicities.

With exact (rational) coefficients, the usual case at an isolated equilibrium once the
parameter values are substituted, the polynomial is split into squarefree factors
(sympy's sqf_list: exact multiplicities). Each factor's roots are simple, computed in
:data:`ROOT_DIGITS`-digit arithmetic, and which of them are real, and which lie on the
imaginary axis, is counted exactly (Sturm sequences of the factor and of the real and
imaginary parts of f(i w)): those parts are exactly zero, not "small". So a real double
root prints as ``3.30151 (x2)``, not as two roots ``3.30151-6.2571e-08i`` (the error of a
double root in double precision, sqrt(eps) |lam|, which the old display showed).

With inexact coefficients (a sample point of a continuum), the roots come from
:func:`numeric_roots`; for display, roots closer than :data:`CLUSTER_TOL` (relative) are
one multiple root (the mean of the cluster, accurate far beyond its members), and parts
below :data:`CLEAN_TOL` (relative) are zero: below what the 50-digit roots resolve.
"""

from __future__ import annotations

import mpmath
import numpy as np
import sympy as sp

#: Working precision (digits) of the root computations.
ROOT_DIGITS = 50
#: Roots whose real parts all exceed this (relative) in double precision keep their signs;
#: otherwise they are recomputed in ROOT_DIGITS-digit arithmetic.
FAST_PATH_MARGIN = 1e-6
#: Inexact coefficients: roots closer than this (relative to 1 + |lam|) are shown as one
#: multiple root. A k-fold root computed in 50 digits spreads over ~1e-50/k, so this
#: groups roots of multiplicity up to 4 and splits distinct roots farther apart.
CLUSTER_TOL = 1e-10
#: Inexact coefficients: real or imaginary parts below this (relative to 1 + |lam|) are
#: shown as zero (the 50-digit roots do not resolve them).
CLEAN_TOL = 1e-30

_W = sp.Symbol("w", real=True)
_LAM = sp.Symbol("lam")


def numeric_roots(coeffs, fast: bool = True) -> list[complex]:
    """The roots of the polynomial with coefficients ``coeffs`` (sympy numbers, highest
    power first): in double precision when ``fast`` and every real part is clearly away
    from zero, else in ROOT_DIGITS-digit arithmetic."""
    if len(coeffs) <= 1:
        return []
    if fast:
        try:
            roots = np.roots(np.array([complex(sp.N(c, 17)) for c in coeffs]))
            nonzero = [r for r in roots if abs(r) > 1e-6]
            if len(nonzero) == len(roots) and all(
                    abs(r.real) > FAST_PATH_MARGIN * (1 + abs(r)) for r in nonzero):
                return [complex(r) for r in roots]
        except (TypeError, ValueError, np.linalg.LinAlgError):
            pass
    with mpmath.workdps(ROOT_DIGITS):
        mp = [mpmath.mpmathify(complex(sp.N(c, ROOT_DIGITS))) if not c.is_real else
              mpmath.mpf(str(sp.N(c, ROOT_DIGITS))) for c in coeffs]
        try:
            roots = mpmath.polyroots(mp, maxsteps=400, extraprec=4 * ROOT_DIGITS)
        except mpmath.libmp.libhyper.NoConvergence:
            return [complex(r) for r in np.roots([complex(c) for c in mp])]
        return [complex(r) for r in roots]


def axis_root_count(f: sp.Poly) -> int:
    """The number of distinct roots of ``f`` (rational coefficients) on the imaginary
    axis, zero included: the real common roots w of R and I, f(i w) = R(w) + i I(w)."""
    R, I = sp.Integer(0), sp.Integer(0)
    for (j,), c in f.terms():
        if j % 2 == 0:
            R += c * (-1) ** (j // 2) * _W**j
        else:
            I += c * (-1) ** ((j - 1) // 2) * _W**j
    G = sp.gcd(sp.Poly(R, _W, domain="QQ"), sp.Poly(I, _W, domain="QQ"))
    return 0 if G.degree() <= 0 else G.sqf_part().count_roots()


def exact_root_groups(coeffs) -> list[tuple[complex, int]] | None:
    """The distinct roots with their multiplicities, for rational ``coeffs`` (None
    otherwise): real roots have imaginary part exactly 0, roots on the imaginary axis
    real part exactly 0."""
    if not coeffs or not all(sp.sympify(c).is_Rational for c in coeffs):
        return None
    poly = sp.Poly(list(coeffs), _LAM, domain="QQ")
    if poly.degree() <= 0:
        return []
    groups: list[tuple[complex, int]] = []
    for f, k in poly.sqf_list()[1]:
        roots = numeric_roots(f.all_coeffs(), fast=False)
        real, axis = f.count_roots(), axis_root_count(f)
        # Real roots and roots on the axis counted exactly: the computed ones nearest the
        # real axis (the imaginary axis) are they.
        by_imag = sorted(range(len(roots)), key=lambda i: abs(roots[i].imag))
        for i in by_imag[:real]:
            roots[i] = complex(roots[i].real, 0.0)
        by_real = sorted(range(len(roots)), key=lambda i: abs(roots[i].real))
        for i in by_real[:axis]:
            roots[i] = complex(0.0, roots[i].imag)
        groups.extend((r, k) for r in roots)
    return sorted(groups, key=_order)


def _order(group: tuple[complex, int]) -> tuple[float, float]:
    """Roots in the order shown: by real part, then the positive imaginary part first."""
    return (group[0].real, -group[0].imag)


def clustered(roots: list[complex]) -> list[tuple[complex, int]]:
    """Inexactly computed roots as distinct roots with multiplicities: a cluster within
    CLUSTER_TOL is one root (its mean), parts below CLEAN_TOL are zero."""
    left = sorted(roots, key=lambda r: (r.real, r.imag))
    groups: list[tuple[complex, int]] = []
    while left:
        first = left.pop(0)
        members = [first] + [r for r in left
                             if abs(r - first) <= CLUSTER_TOL * (1 + abs(first))]
        for r in members[1:]:
            left.remove(r)
        mean = sum(members) / len(members)
        scale = CLEAN_TOL * (1 + abs(mean))
        mean = complex(0.0 if abs(mean.real) <= scale else mean.real,
                       0.0 if abs(mean.imag) <= scale else mean.imag)
        groups.append((mean, len(members)))
    return sorted(groups, key=_order)


def format_root(z: complex, multiplicity: int = 1) -> str:
    """A root as printed: ``-0.5+2i``, ``3.30151``, ``2i``, with `` (xk)`` for a k-fold
    root."""
    if z.imag == 0:
        text = f"{z.real:.6g}"
    elif z.real == 0:
        text = f"{z.imag:.6g}i"
    else:
        text = f"{z.real:.6g}{z.imag:+.6g}i"
    return text + (f" (x{multiplicity})" if multiplicity > 1 else "")
