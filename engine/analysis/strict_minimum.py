"""Is an equilibrium a strict local minimum of W = V - T0 on the constraint manifold?

Strict means strict: a positive-definite restricted Hessian decides it, and where the
Hessian is only semidefinite the higher-order terms along its null directions decide.

The manifold phi = 0 is written near the point q* as a graph over k free coordinates s
(implicit function theorem: the dependent coordinates as Taylor series in s, to
:data:`SERIES_ORDER`); w(s) = W(q(s)) - W(q*) is expanded likewise. Then

- a nonzero linear term: q* is not a critical point of W on the manifold;
- the Hessian of w positive definite: strict minimum; a negative eigenvalue: no minimum;
- otherwise the positive directions are eliminated (splitting lemma: dw/dy_+ = 0 solved
  as a series in the null coordinates y_0), and the lowest nonzero homogeneous part F of
  the reduced w0(y_0) decides: odd degree, or negative somewhere on the unit sphere: no
  minimum; even degree and positive on the unit sphere: strict minimum; else undecided.

All numbers are carried with :data:`DIGITS` significant digits (parameters are already
numbers), so an exactly vanishing coefficient comes out at the 1e-28 level.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import sympy as sp

#: Taylor order of the series (the hoop at omega^2 = g/R needs 4; the bead at a = 0 too).
SERIES_ORDER = 6
#: Significant digits of the series coefficients.
DIGITS = 30
#: Coefficients below this (relative to the largest Hessian entry, at least 1) are zero,
#: for points known exactly (symbolic solve); points found numerically use NUMERIC_TOL.
EXACT_TOL = 1e-20
NUMERIC_TOL = 1e-8
#: Unit-sphere samples at which a form of several null coordinates is minimized.
SPHERE_SAMPLES = 400

STRICT = "strict minimum"
NOT_MINIMUM = "no minimum"
NOT_CRITICAL = "not critical"
UNDECIDED = "undecided"
NO_DIRECTIONS = "no free directions"


@dataclass(frozen=True)
class MinimumTest:
    """The outcome at one point.

    Attributes
    ----------
    kind : str
        :data:`STRICT`, :data:`NOT_MINIMUM`, :data:`NOT_CRITICAL`, :data:`UNDECIDED` or
        :data:`NO_DIRECTIONS`.
    order : int
        The Taylor order that decided (2 for the Hessian; 0 when not decided).
    eigenvalues : tuple of float
        Eigenvalues of the restricted Hessian in an orthonormal tangent basis, shape (k,).
    detail : str
    """

    kind: str
    order: int
    eigenvalues: tuple[float, ...]
    detail: str


def _num(e) -> sp.Float:
    return sp.Float(sp.N(e, DIGITS), DIGITS)


def taylor(expr: sp.Expr, q: tuple, point: dict, delta: tuple, order: int) -> sp.Expr:
    """The Taylor polynomial of ``expr`` at ``point`` in the offsets ``delta`` (q = q* +
    delta), to total degree ``order``, numeric coefficients."""
    n = len(q)
    derivs = {(0,) * n: expr}
    out = _num(expr.xreplace(point))
    for degree in range(1, order + 1):
        for alpha in _multi_indices(n, degree):
            i = next(k for k, a in enumerate(alpha) if a)
            parent = tuple(a - (k == i) for k, a in enumerate(alpha))
            d = derivs[parent]
            d = sp.diff(d, q[i]) if d != 0 and d.has(q[i]) else sp.Integer(0)
            derivs[alpha] = d
            if d == 0:
                continue
            c = _num(d.xreplace(point)) / math.prod(math.factorial(a) for a in alpha)
            if c != 0:
                out += c * sp.Mul(*(delta[k] ** a for k, a in enumerate(alpha)))
    return out


def _multi_indices(n: int, degree: int):
    for combo in itertools.combinations_with_replacement(range(n), degree):
        alpha = [0] * n
        for k in combo:
            alpha[k] += 1
        yield tuple(alpha)


def truncate(expr: sp.Expr, gens: tuple, order: int) -> sp.Expr:
    """``expr`` (a polynomial in ``gens``) without its terms of degree above ``order``."""
    expr = sp.expand(expr)
    if not gens or expr == 0:
        return expr
    p = sp.Poly(expr, *gens)
    return sum((c * sp.Mul(*(g ** k for g, k in zip(gens, m, strict=True)))
                for m, c in p.terms() if sum(m) <= order), sp.Integer(0))


def restricted_series(W: sp.Expr, phi: list, q: tuple, point: dict, order: int
                      ) -> tuple[sp.Expr, tuple, np.ndarray]:
    """(w, s, P): w(s) = W(q(s)) - W(q*) to ``order`` in the free coordinates s, and the
    tangent map P = dq/ds at s = 0, shape (n, k)."""
    n = len(q)
    delta = sp.symbols(f"_d0:{n}")
    W_t = taylor(W, q, point, delta, order)
    if not phi:
        return sp.expand(W_t - W_t.xreplace({d: 0 for d in delta})), delta, np.eye(n)
    phi_t = [taylor(f, q, point, delta, order) for f in phi]
    J = np.array([[float(sp.diff(f, d).xreplace({e: 0 for e in delta})) for d in delta]
                  for f in phi_t], dtype=float)
    _, sv, _ = np.linalg.svd(J)
    rank = int((sv > 1e-10 * max(1.0, sv.max(initial=0.0))).sum())
    rows = scipy.linalg.qr(J.T, pivoting=True)[2][:rank]
    cols = scipy.linalg.qr(J[rows], pivoting=True)[2]
    dep, free = sorted(cols[:rank]), sorted(cols[rank:])
    s = tuple(delta[i] for i in free)
    J_dd = sp.Matrix([[_num(J[r, c]) for c in dep] for r in rows])
    J_dd_inv = J_dd.inv()
    linear = [sum((_num(J[r, c]) * delta[c] for c in range(n)), sp.Integer(0)) for r in rows]
    rest = [sp.expand(phi_t[r] - linear[k]) for k, r in enumerate(rows)]
    # Fixed point: J_dd d_dep = -(J_ds s + rest(s, d_dep)), one more correct order each pass.
    dep_series = {delta[c]: sp.Integer(0) for c in dep}
    J_ds_s = [sum((_num(J[r, c]) * delta[c] for c in free), sp.Integer(0)) for r in rows]
    for _ in range(order):
        rhs = sp.Matrix([-(J_ds_s[k] + rest[k].xreplace(dep_series)) for k in range(rank)])
        new = J_dd_inv * rhs
        dep_series = {delta[c]: truncate(new[k], s, order) for k, c in enumerate(dep)}
    w = truncate(W_t.xreplace(dep_series), s, order)
    w = sp.expand(w - w.xreplace({d: 0 for d in s}))
    P = np.zeros((n, len(free)))
    for j, c in enumerate(free):
        P[c, j] = 1.0
        for dc in dep:
            P[dc, j] = float(sp.diff(dep_series[delta[dc]], delta[c])
                             .xreplace({d: 0 for d in s}))
    return w, s, P


def strict_minimum(W: sp.Expr, phi: list, q: tuple, point: dict, exact: bool = True
                   ) -> MinimumTest:
    """Whether ``point`` is a strict local minimum of ``W`` on phi = 0 (see the module
    docstring); ``exact``: the point is known exactly (tighter zero tolerance)."""
    point = {k: _num(v) for k, v in point.items()}
    w, s, P = restricted_series(W, phi, q, point, 2)
    if not s:
        return MinimumTest(NO_DIRECTIONS, 0, (), "no free directions on the constraint "
                           "manifold")
    zero = {d: 0 for d in s}
    grad = np.array([float(sp.diff(w, d).xreplace(zero)) for d in s])
    H = np.array([[float(sp.diff(w, a, b).xreplace(zero)) for b in s] for a in s])
    scale = max(1.0, float(np.abs(H).max(initial=0.0)), float(np.abs(grad).max()))
    tol = (EXACT_TOL if exact else NUMERIC_TOL) * scale
    eig = _orthonormal_eigenvalues(H, P)
    shown = ", ".join(f"{e:.6g}" for e in eig)
    if np.abs(grad).max() > tol:
        return MinimumTest(NOT_CRITICAL, 1, eig, "not a critical point of V - T0 on the "
                           f"constraint manifold (restricted gradient {np.abs(grad).max():.3g})")
    lam, vecs = np.linalg.eigh(H)
    if lam.min() < -tol:
        return MinimumTest(NOT_MINIMUM, 2, eig, "no minimum of V - T0 on the constraint "
                           f"manifold (restricted Hessian eigenvalues {shown})")
    if lam.min() > tol:
        return MinimumTest(STRICT, 2, eig, "V - T0 has a strict minimum on the constraint "
                           f"manifold (restricted Hessian eigenvalues {shown})")
    return _higher_order(W, phi, q, point, lam, vecs, tol, eig, shown)


def _orthonormal_eigenvalues(H: np.ndarray, P: np.ndarray) -> tuple[float, ...]:
    """Eigenvalues of the Hessian in an orthonormal basis of the tangent space (the
    numbers do not depend on which coordinates were taken as free)."""
    C = np.linalg.cholesky(P.T @ P)
    Ci = np.linalg.inv(C)
    return tuple(float(e) for e in np.linalg.eigvalsh(Ci @ H @ Ci.T))


def _higher_order(W, phi, q, point, lam, vecs, tol, eig, shown) -> MinimumTest:
    """Decide a semidefinite Hessian by the terms of order 3 .. SERIES_ORDER along its
    null directions (splitting lemma)."""
    w, s, _ = restricted_series(W, phi, q, point, SERIES_ORDER)
    null = [i for i, v in enumerate(lam) if abs(v) <= tol]
    pos = [i for i, v in enumerate(lam) if v > tol]
    y0 = sp.symbols(f"_y0:{len(null)}")
    yp = sp.symbols(f"_yp0:{len(pos)}")
    rot = {d: sum((_num(vecs[j, i]) * y for i, y in zip(null + pos, y0 + yp, strict=True)),
                  sp.Integer(0)) for j, d in enumerate(s)}
    wy = truncate(w.xreplace(rot), y0 + yp, SERIES_ORDER)
    # Solve dw/dy_+ = 0 for y_+ as a series in y_0: lam_i y_i = -(dw/dy_i - lam_i y_i).
    sol = {y: sp.Integer(0) for y in yp}
    for _ in range(SERIES_ORDER):
        sol = {y: truncate(-(sp.diff(wy, y) - _num(lam[i]) * y).xreplace(sol) / _num(lam[i]),
                           y0, SERIES_ORDER) for y, i in zip(yp, pos, strict=True)}
    w0 = truncate(wy.xreplace(sol), y0, SERIES_ORDER)
    poly = sp.Poly(w0, *y0) if w0 != 0 else None
    for degree in range(3, SERIES_ORDER + 1):
        form = {m: float(c) for m, c in (poly.terms() if poly else [])
                if sum(m) == degree and abs(float(c)) > tol}
        if not form:
            continue
        where = f"order-{degree} terms along the Hessian's null direction(s)"
        if degree % 2:
            return MinimumTest(NOT_MINIMUM, degree, eig, "no minimum of V - T0 on the "
                               f"constraint manifold ({where} are odd; restricted Hessian "
                               f"eigenvalues {shown})")
        low = _sphere_minimum(form, len(y0))
        high = -_sphere_minimum({m: -c for m, c in form.items()}, len(y0))
        if low > tol * max(1.0, abs(high)):
            return MinimumTest(STRICT, degree, eig, "V - T0 has a strict minimum on the "
                               f"constraint manifold ({where} are positive definite; "
                               f"restricted Hessian eigenvalues {shown})")
        if low < -tol * max(1.0, abs(high)):
            return MinimumTest(NOT_MINIMUM, degree, eig, "no minimum of V - T0 on the "
                               f"constraint manifold ({where} take negative values; "
                               f"restricted Hessian eigenvalues {shown})")
        break
    return MinimumTest(UNDECIDED, 0, eig, "restricted Hessian is singular and the terms up "
                       f"to order {SERIES_ORDER} along its null directions do not decide "
                       f"(restricted Hessian eigenvalues {shown})")


def _sphere_minimum(form: dict, k: int) -> float:
    """The minimum of the homogeneous polynomial ``form`` (monomial -> coefficient) on
    the unit sphere of R^k (exact for k = 1; sampled and refined otherwise)."""
    def value(y):
        return sum(c * np.prod(np.asarray(y) ** np.asarray(m)) for m, c in form.items())

    if k == 1:
        return min(value([1.0]), value([-1.0]))
    from scipy.optimize import minimize

    rng = np.random.default_rng(0)
    points = rng.normal(size=(SPHERE_SAMPLES, k))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    values = [value(p) for p in points]
    best = points[int(np.argmin(values))]
    res = minimize(lambda y: value(y / np.linalg.norm(y)), best, method="Nelder-Mead",
                   options={"xatol": 1e-12, "fatol": 1e-15})
    return float(min(min(values), res.fun))
