"""The spatial double pendulum of two rods with spherical joints
(specs/bodies/double_pendulum_3d.yaml) against a minimal-coordinate reference derived and
integrated here: each rod's direction by two spherical angles, u = (sin th cos ph,
sin th sin ph, -cos th). Neither rod spins about its own axis (zero at the start, and the
joint forces and gravity act on the axis), so each is a rod of transverse inertia J about
its centre: T = sum m |c_dot|^2 / 2 + J |u_dot|^2 / 2."""

from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import cdyn

SPEC = Path(__file__).resolve().parents[2] / "specs" / "bodies" / "double_pendulum_3d.yaml"
#: The spec's parameters.
M, L, A, G, TILT1, TILT2, SPIN1 = 1.0, 1.0, 0.05, 9.81, 0.6, 1.0, 1.5
J = M * L**2 / 12 + M * A**2 / 4


def reference(t_eval):
    """Tip of rod 2 (N, 3) from the minimal coordinates (th1, ph1, th2, ph2)."""
    q = sp.symbols("th1 ph1 th2 ph2")
    qd = sp.symbols("th1d ph1d th2d ph2d")

    def u(th, ph):
        return sp.Matrix([sp.sin(th) * sp.cos(ph), sp.sin(th) * sp.sin(ph), -sp.cos(th)])

    u1, u2 = u(q[0], q[1]), u(q[2], q[3])

    def rate(v):
        return v.jacobian(q) * sp.Matrix(qd)

    c1, c2 = L / 2 * u1, L * u1 + L / 2 * u2
    T = sum(M * (rate(c).T * rate(c))[0] / 2 for c in (c1, c2)) + \
        sum(J * (rate(v).T * rate(v))[0] / 2 for v in (u1, u2))
    V = M * G * (c1[2] + c2[2])
    Lag = T - V
    p = sp.Matrix([sp.diff(Lag, v) for v in qd])
    mass = p.jacobian(qd)
    rhs = sp.Matrix([sp.diff(Lag, s) for s in q]) - p.jacobian(q) * sp.Matrix(qd)
    f_mass = sp.lambdify((q, qd), mass)
    f_rhs = sp.lambdify((q, qd), rhs)
    f_tip = sp.lambdify((q,), L * u1 + L * u2)

    def ode(_, y):
        return np.r_[y[4:], np.linalg.solve(np.array(f_mass(y[:4], y[4:]), float),
                                            np.array(f_rhs(y[:4], y[4:]), float).ravel())]

    # rod1 along (0, sin TILT1, -cos TILT1): th1 = TILT1, ph1 = pi/2; its direction moves
    # at u1_dot = (-SPIN1, 0, 0) = ph1_dot d u1/d ph1; rod2 along (-sin TILT2, 0, -cos TILT2)
    # at rest
    y0 = [TILT1, np.pi / 2, TILT2, np.pi, 0.0, SPIN1 / np.sin(TILT1), 0.0, 0.0]
    sol = solve_ivp(ode, (t_eval[0], t_eval[-1]), y0, method="DOP853", rtol=1e-12,
                    atol=1e-13, t_eval=t_eval)
    assert sol.success
    return np.array([np.ravel(f_tip(y)) for y in sol.y[:4].T])


def tip(result):
    """Rod 2's lower end, L below its reference point along its axis: o2 + R2 (0, 0, -L)."""
    names = list(result.coordinates)
    o = result.q[:, [names.index(f"rod2_{a}") for a in "xyz"]]
    p = result.bodies["rod2"]["quaternion"]
    p = p / np.linalg.norm(p, axis=1)[:, None]
    p0, p1, p2, p3 = p.T
    axis = np.c_[2 * (p1 * p3 + p0 * p2), 2 * (p2 * p3 - p0 * p1),
                 p0**2 - p1**2 - p2**2 + p3**2]
    return o - L * axis


@pytest.mark.slow  # about 12 s alone: the sympy derivation and both integrations
def test_spatial_double_pendulum_against_minimal_coordinates():
    result = cdyn.run(SPEC, t_end=3)
    assert result.status == "ok"
    expected = reference(result.t)
    assert np.abs(tip(result) - expected).max() < 1e-7
    assert np.ptp(expected[:, 0]) > 0.3  # out of the initial plane: a 3-D motion
    # the spin of each rod about its own axis stays zero
    for rod in ("rod1", "rod2"):
        assert np.abs(result.bodies[rod]["omega_body"][:, 2]).max() < 1e-9
