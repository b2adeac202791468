# Planar double pendulum in its two angles (from the downward vertical), written as a
# kinetic energy T(q, q_dot) and a potential V(q): cdyn derives M = d2T/dq_dot2 and the
# velocity forces. The same system in Cartesian coordinates with two length constraints is
# double_pendulum_cartesian.yaml; the two give the same motion (tests/model/test_lagrangian.py).
#   x1 = l1 sin th1, y1 = -l1 cos th1, x2 = x1 + l2 sin th2, y2 = y1 - l2 cos th2.
# Initial data chosen in the regular (quasi-periodic) regime, so that two integrations at
# rtol 1e-12 can be compared to 1e-8 over t in [0, 10].
cdyn: 1
name: double_pendulum_angles
description: double pendulum in angles, kinetic_energy and potential
coordinates: [th1, th2]
parameters:
  m1: 1
  m2: 1.5
  l1: 1
  l2: 0.8
  g: 9.81
  th10: 0.5        # initial angles and angular velocities (shared with the Cartesian spec)
  th20: -0.3
  w10: 0.2
  w20: 0
kinetic_energy: >-
  (m1 + m2)*l1**2*th1_dot**2/2 + m2*l2**2*th2_dot**2/2
  + m2*l1*l2*th1_dot*th2_dot*cos(th1 - th2)
potential: -(m1 + m2)*g*l1*cos(th1) - m2*g*l2*cos(th2)
initial:
  q: {th1: th10, th2: th20}
  q_dot: {th1: w10, th2: w20}
simulate:
  t_end: 10
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 1001
