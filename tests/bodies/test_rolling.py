"""A ball rolling on a spinning turntable (specs/bodies/ball_on_turntable.yaml), with its
true rotation: with the contact force F, m v' = F and J omega' = (-r e_z) x F; the rolling
constraint's time derivative eliminates F and, for J = 2 m r^2 / 5, leaves
v' = (2 Omega / 7) e_z x v: the centre's velocity turns at 2 Omega / 7, the centre circles."""

from pathlib import Path

import numpy as np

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
