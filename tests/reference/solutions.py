"""Independent reference solutions, written out by hand (nothing here calls cdyn).

Each ``ref_*`` is Eq. (5) of Udwadia & Bulatovic, or a reduced equation, written out for one
system of ``specs/stiff/`` or the paper's examples, and integrated directly with scipy at
tight tolerances (or a closed form); ``psi_*`` recompute a nonholonomic residual from stored
states, ``CARAXIS_T3`` is the IVP Test Set's published reference, and :func:`loglog_slope`
is an independent growth-exponent fit of stored residuals. Used by ``tests/run/``,
``tests/compiled/`` and ``specs/stiff/measure.py`` (the study's findings table).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

# --- the references --------------------------------------------------------------
# Each one is Eq. (5) (or a reduced equation) written out by hand for that system.

def _tight(f, t, y0, method="DOP853", **kw):
    opts = {"rtol": 1e-13, "atol": 1e-14} if method == "DOP853" else {"rtol": 1e-12,
                                                                      "atol": 1e-14}
    opts.update(kw)
    sol = solve_ivp(f, (t[0], t[-1]), y0, method=method, t_eval=t, **opts)
    assert sol.status == 0, sol.message
    return sol.y.T


def ref_stiff_spring(t, K=1e6, c=1e3, k1=1.0, k2=-1.0, g=1.0):
    """Eq. (5) for stiff_spring: A = [1, -x2, 0], b = x2_dot**2 - g sin t (scipy DOP853 at
    rtol 1e-11: stability-bound, so far below its tolerance; scipy Radau at 1e-12 agrees
    to 2e-11 but takes 16 s). Returns q (N, 3)."""

    def f(t, y):
        x1, x2, x3, v1, v2, v3 = y
        a = np.array([-k1 * x1, -k2 * x2 - K * (x2 - x3) - c * (v2 - v3),
                      -K * (x3 - x2) - c * (v3 - v2)])
        A = np.array([1.0, -x2, 0.0])
        b = v2**2 - g * math.sin(t)
        return [v1, v2, v3, *(a + A * (b - A @ a) / (A @ A))]

    y0 = [0.125, 0.5, 0.5, 1.25, 0.5, 0.5]
    return _tight(f, t, y0, rtol=1e-11, atol=1e-13)[:, :3]


def ref_strong_damping(t, k=1.0, c=1e4, u0=1.0):
    """Closed form of u'' + c u' + k u = 0, u(0) = u0, u'(0) = 0, mapped to (x1, x2) =
    u (1, 1)/sqrt(2). Returns (q, q_dot)."""
    d = math.sqrt(c * c - 4 * k)
    s2 = -(c + d) / 2
    s1 = -2 * k / (c + d)  # the small root without cancellation
    u = u0 * (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)
    ud = u0 * s1 * s2 * (np.exp(s1 * t) - np.exp(s2 * t)) / (s2 - s1)
    r = 1 / math.sqrt(2)
    return np.column_stack([u * r, u * r]), np.column_stack([ud * r, ud * r])


def ref_ex02(t, g=0.2499, c1=1.0, c3=-0.6, k1=1.0, k2=1.0):
    """Example 2, Eq. (35): A = [2 x1 + 1, -(x2 + 1)], b = -2 x1_dot**2 + x2_dot**2 -
    g sin t; initial data Eqs. (38)-(39), + root. Returns q (N, 2)."""

    def f(t, y):
        x1, x2, v1, v2 = y
        A = np.array([2 * x1 + 1, -(x2 + 1)])
        a = np.array([-k1 * x1, -k2 * x2])
        b = -2 * v1**2 + v2**2 - g * math.sin(t)
        return [v1, v2, *(a + A * (b - A @ a) / (A @ A))]

    x2 = -1 + math.sqrt(1 + 2 * c1**2 + 2 * c1)
    v2 = (c3 * (2 * c1 + 1) - g) / (x2 + 1)
    return _tight(f, t, [c1, x2, c3, v2])[:, :2]


def ref_ex03(t, p=11, s=6, r=8, k1=1.0, k2=1.0, c2=0.5, c4=3.0):
    """Example 3, Eq. (45): A = [x1**(p-1) + 1, -(x2**(s-1) + x2**(r-1))],
    b = -(p-1) x1**(p-2) x1_dot**2 + ((s-1) x2**(s-2) + (r-1) x2**(r-2)) x2_dot**2;
    x1(0) from phi = 0 by Newton, x1_dot(0) from phi_dot = 0. Returns q (N, 2)."""

    def f(t, y):
        x1, x2, v1, v2 = y
        A = np.array([x1 ** (p - 1) + 1, -(x2 ** (s - 1) + x2 ** (r - 1))])
        a = np.array([-k1 * x1, -k2 * x2])
        b = -(p - 1) * x1 ** (p - 2) * v1**2 + ((s - 1) * x2 ** (s - 2)
                                                + (r - 1) * x2 ** (r - 2)) * v2**2
        return [v1, v2, *(a + A * (b - A @ a) / (A @ A))]

    rhs = c2**s / s + c2**r / r
    x1 = 0.0
    for _ in range(50):
        x1 -= (x1**p / p + x1 - rhs) / (x1 ** (p - 1) + 1)
    v1 = (c2 ** (s - 1) + c2 ** (r - 1)) * c4 / (x1 ** (p - 1) + 1)
    return _tight(f, t, [x1, c2, v1, c4])[:, :2]


def ref_rank_loss(t, ts=1.0):
    """Closed form of rank_loss_tangent_cylinders (smooth branch). Returns (q, q_dot)."""
    s = t - ts
    w = np.sqrt(1 - s**2 / 4)
    q = np.column_stack([1 - s**2 / 2, s * w, np.cos(t)])
    qd = np.column_stack([-s, w - s**2 / (4 * w), -np.sin(t)])
    return q, qd


def ref_ex01(t, k1=1.0, k2=-1.0, g=1.0, c2=0.5, c4=0.5):
    """Example 1 via the paper's reduced equation (24), mapped back by (22)-(23).
    Returns (q, q_dot)."""

    def f(t, y):
        q, v = y
        return [v, -(q * v**2 + k2 * q + k1 * q * (0.5 * q**2 + g * math.sin(t))
                     - g * q * math.sin(t)) / (1 + q**2)]

    x2, v2 = _tight(f, t, [c2, c4]).T
    x1 = 0.5 * x2**2 + g * np.sin(t)
    v1 = x2 * v2 + g * np.cos(t)
    return np.column_stack([x1, x2]), np.column_stack([v1, v2])


def _reduced_1dof(t, curve, x0, v0, force):
    """A unit point on a curve q = curve(x) (1 DOF x): Lagrange's equation
    (T.T) x'' + (T.T') x'**2 = T.Q with T = dq/dx, T' = d2q/dx2."""

    def f(t, y):
        x, v = y
        q, T, T2 = curve(x)
        Q = force(q)
        return [v, (T @ Q - (T @ T2) * v * v) / (T @ T)]

    xs, vs = _tight(f, t, [x0, v0]).T
    return np.array([curve(x)[0] for x in xs]), xs, vs


def ref_ex06b(t, alpha=1.0, a=0.5, b=0.5, p=0.2):
    """Example 6B reduced to x: z = x**2, y = x**3/3 + x**2 + d (Eq. 96). Returns q."""
    d = b - a**3 / 3 - a**2

    def curve(x):
        return (np.array([x, x**3 / 3 + x**2 + d, x**2]), np.array([1, x**2 + 2 * x, 2 * x]),
                np.array([0, 2 * x + 2, 2]))

    q, _, _ = _reduced_1dof(t, curve, a, p, lambda q: np.array([-alpha * q[1], alpha * q[0],
                                                                -1.0]))
    return q


def ref_ex06c(t, alpha=1.0, a=0.2, b=0.5, c=0.3, r=0.1):
    """Example 6C reduced to x: y = b exp(2(x - a)), z = (y - (b - 2c))/2 (Eq. 97);
    x_dot(0) = r/b. Returns q."""
    d2 = b - 2 * c

    def curve(x):
        y = b * math.exp(2 * (x - a))
        return (np.array([x, y, (y - d2) / 2]), np.array([1, 2 * y, y]),
                np.array([0, 4 * y, 2 * y]))

    q, _, _ = _reduced_1dof(t, curve, a, r / b,
                            lambda q: np.array([-alpha * q[1], alpha * q[0], -1.0]))
    return q


def ref_ex06d(t, a=0.2, b=0.5, c=0.3, r=0.1):
    """Example 6D: x = a, y = b, z'' = -1 (closed form). Returns q."""
    return np.column_stack([np.full_like(t, a), np.full_like(t, b), c + r * t - t**2 / 2])


def ref_parallelogram(t, l=1.0, d=2.0, g=9.81, th0=-0.5, w0=0.0):
    """redundant_parallelogram: both tips on their cranks at one angle th, with the
    pendulum equation th'' = -(g/l) cos(th) (T and V of the translating coupler). Returns
    (q, q_dot) with q = [x1, y1, x2, y2]."""
    th, w = _tight(lambda t, y: [y[1], -(g / l) * math.cos(y[0])], t, [th0, w0]).T
    c, s = l * np.cos(th), l * np.sin(th)
    return (np.column_stack([c, s, d + c, s]),
            np.column_stack([-s * w, c * w, -s * w, c * w]))


def ref_slider_crank(t, r=0.5, L=1.5, w=2 * math.pi):
    """redundant_slider_crank: th = w t, r sin(th) = L sin(ph), x = r cos(th) + L cos(ph)
    (closed form). Returns (q, q_dot) with q = [th, ph, x]."""
    th = w * t
    ph = np.arcsin(r * np.sin(th) / L)
    ph_dot = r * w * np.cos(th) / (L * np.cos(ph))
    x = r * np.cos(th) + L * np.cos(ph)
    x_dot = -r * w * np.sin(th) - L * np.sin(ph) * ph_dot
    return (np.column_stack([th, ph, x]),
            np.column_stack([np.full_like(t, w), ph_dot, x_dot]))


def psi_ex10b(q, qd):
    return qd[:, 1] - q[:, 2] * qd[:, 0] - qd[:, 2] ** 2


def psi_ex12(q, qd):
    return qd[:, 1] - (qd[:, 2] ** 2 - qd[:, 0] ** 2) / 2


#: IVP Test Set, problem caraxis: reference solution at t = 3 (positions, velocities).
CARAXIS_T3 = np.array([
    0.493455784275402809122e-1, 0.496989460230171153861e0, 0.104174252488542151681e1,
    0.373911027265361256927e0, -0.770583684040972357970e-1, 0.744686658723778553466e-2,
    0.175568157537232222276e-1, 0.770341043779251976443e0])


def loglog_slope(t, r, t0=10.0, windows=40):
    """Growth exponent k of |r| ~ t**k: a least-squares line through the maxima of |r|
    on log-spaced windows of [t0, t_end] (the envelope; single samples near zero
    crossings would dominate a fit of the raw values)."""
    edges = np.geomspace(t0, t[-1], windows + 1)
    tc, rc = [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (t >= lo) & (t < hi)
        if m.any() and np.abs(r[m]).max() > 0:
            tc.append(math.sqrt(lo * hi))
            rc.append(np.abs(r[m]).max())
    k, _ = np.polyfit(np.log(tc), np.log(rc), 1)
    return float(k)
