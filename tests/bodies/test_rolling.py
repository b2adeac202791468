"""Rolling bodies with their true rotation: a coin in its gyroscopic steady circle
(specs/bodies/rolling_coin.yaml, the closed form below) and a ball rolling on a spinning
turntable (specs/bodies/ball_on_turntable.yaml): with the contact force F, m v' = F and
J omega' = (-r e_z) x F; the rolling constraint's time derivative eliminates F and, for
J = 2 m r^2 / 5, leaves v' = (2 Omega / 7) e_z x v: the centre's velocity turns at
2 Omega / 7, the centre circles."""

from pathlib import Path

import numpy as np
import pytest

import cdyn

SPEC = Path(__file__).resolve().parents[2] / "specs" / "bodies" / "ball_on_turntable.yaml"
#: The spec's table rate, start radius and speed.
OMEGA, X0, V0 = 3.0, 0.5, 0.2


def test_ball_centre_circles_at_two_sevenths_of_the_table_rate():
    result = cdyn.run(SPEC)
    assert result.status == "ok"
    t = result.t
    kappa = 2 * OMEGA / 7
    # v(t) = v0 turned by kappa t; x(t) = x0 - e_z x (v(t) - v0) / kappa
    v = V0 * np.c_[-np.sin(kappa * t), np.cos(kappa * t)]
    x = np.c_[X0 + (v[:, 1] - V0) / kappa, -v[:, 0] / kappa]
    names = list(result.coordinates)
    ix, iy = names.index("ball_x"), names.index("ball_y")
    assert np.abs(result.q_dot[:, [ix, iy]] - v).max() < 1e-9
    assert np.abs(result.q[:, [ix, iy]] - x).max() < 1e-9
    assert kappa * t[-1] > 2 * np.pi  # at least one full circle


COIN = Path(__file__).resolve().parents[2] / "specs" / "bodies" / "rolling_coin.yaml"
#: The coin's radius, gravity, tilt of its axis above the horizontal, precession rate.
A, G, ALPHA, PRECESSION = 0.1, 9.81, 0.3, 3.0


def coin_radius():
    """The steady circle of a rolling thin disk (A = m a^2/4, C = m a^2/2), from
    Newton-Euler in the frame turning at Omega: rolling gives the spin s = -Omega rho / a
    (rho = R_G + a sin(alpha), the contact circle) and omega_3 = -Omega R_G / a; the
    angular momentum about G, L = A Omega (e_z - sin(alpha) e3) + C omega_3 e3, turns at
    Omega, and Omega e_z x L equals the contact force's torque about G, with the force
    m (a_G + g e_z), a_G = -Omega^2 R_G toward the axis. That leaves
    Omega^2 cos(alpha) (C R_G / a + A sin(alpha) + m a R_G) = m a g sin(alpha)."""
    return 2 * (G * np.tan(ALPHA) / PRECESSION**2 - A * np.sin(ALPHA) / 4) / 3


def test_rolling_coin_keeps_its_gyroscopic_steady_circle():
    result = cdyn.run(COIN)
    assert result.status == "ok"
    names = list(result.coordinates)
    x, y, z = (result.q[:, names.index(f"disk_{a}")] for a in "xyz")
    assert np.abs(np.hypot(x, y) - coin_radius()).max() < 1e-9
    assert np.abs(z - A * np.cos(ALPHA)).max() < 1e-9
    turned = np.unwrap(np.arctan2(y, x))
    np.testing.assert_allclose(turned, PRECESSION * result.t, atol=1e-8)


@pytest.mark.slow  # a control of the test above: a second run of the coin
def test_a_coin_started_off_the_steady_radius_wobbles():
    # the same start with a radius 2 % off the closed form's is no steady motion
    result = cdyn.run(COIN, overrides={"R_G": float(1.02 * coin_radius())})
    names = list(result.coordinates)
    z = result.q[:, names.index("disk_z")]
    assert np.ptp(z) > 1e-5


def test_ball_with_a_given_position_rolls_the_same(tmp_path):
    # the centre given as [x, y, r] of the spec's own coordinates x, y instead of free:
    # no height row, the same motion
    text = SPEC.read_text().replace("    position: free\n", "    position: [x, y, r]\n")
    text = text.replace("      position: [x0, 0, r]\n      velocity: [0, v0, 0]\n", "")
    text = text.replace("constraints:\n  holonomic:\n    - ball_z - r\n", "constraints:\n")
    text = text.replace("ball_vx", "x_dot").replace("ball_vy", "y_dot")
    text = text.replace("ball_y", "y").replace("ball_x", "x")
    text = text.replace("bodies:\n", "coordinates: [x, y]\ninitial:\n  q: {x: x0, y: 0}\n"
                        "  q_dot: {x: 0, y: v0}\nbodies:\n")
    path = tmp_path / "given.yaml"
    path.write_text(text)
    result = cdyn.run(path)
    assert result.status == "ok"
    assert result.coordinates[:2] == ("x", "y") and len(result.coordinates) == 6
    kappa = 2 * OMEGA / 7
    t = result.t
    v = V0 * np.c_[-np.sin(kappa * t), np.cos(kappa * t)]
    assert np.abs(result.q_dot[:, :2] - v).max() < 1e-9
