"""A revolute joint: a body hinged to the world about the x axis, with its centre of mass
at distance l below the hinge, swings as a compound pendulum,
(J1 + m l^2) th'' = -m g l sin th (integrated here), its hinge axis staying the x axis."""

import numpy as np
from scipy.integrate import solve_ivp

import cdyn
from cdyn.engine.spec.document import load_spec_text

#: Mass, distance of the centre of mass from the hinge, gravity, moments, start angle.
M, L, G, J1, J2, J3, TH0, W0 = 1.0, 0.5, 9.81, 0.02, 0.03, 0.04, 0.7, 0.3

SPEC = f"""\
cdyn: 1
name: hinge
parameters: {{m: {M}, l: {L}, g: {G}, th0: {TH0}, w0: {W0}}}
bodies:
  b:
    mass: m
    inertia: [{J1}, {J2}, {J3}]
    centre_of_mass: [0, 0, -l]
    position: free
    initial:
      position: [0, 0, 0]
      velocity: [0, 0, 0]
      orientation: {{axis: [1, 0, 0], angle: th0}}
      omega: [w0, 0, 0]
joints:
  - {{type: revolute, body: b, at: [0, 0, 0], to: world, to_at: [0, 0, 0],
      axis: [1, 0, 0], to_axis: [1, 0, 0]}}
potential: m*g*b_cz
simulate: {{t_end: 4, rtol: 1e-12, atol: 1e-14}}
output: {{samples: 401}}
"""


def test_hinged_body_swings_as_a_compound_pendulum():
    spec = load_spec_text(SPEC, default_name="hinge")
    assert len(spec.holonomic) == 1 + 3 + 2  # |p| = 1, the point, the axis
    result = cdyn.run(spec)
    assert result.status == "ok"
    ref = solve_ivp(lambda _, y: [y[1], -M * G * L * np.sin(y[0]) / (J1 + M * L**2)],
                    (0, 4), [TH0, W0], method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=result.t)
    angles = result.bodies["b"]["euler_angles"]  # z-x-z: a rotation about x is theta
    p = result.bodies["b"]["quaternion"]
    # the rotation about x by th: p = (cos th/2, sin th/2, 0, 0)
    th = 2 * np.arctan2(p[:, 1], p[:, 0])
    assert np.abs(th - ref.y[0]).max() < 1e-8
    assert np.abs(p[:, 2:]).max() < 1e-10  # no rotation about another axis
    assert np.abs(result.bodies["b"]["omega_world"][:, 0] - ref.y[1]).max() < 1e-7
    assert np.abs(angles[:, 1] - np.abs(ref.y[0])).max() < 1e-7
