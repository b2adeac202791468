# The double pendulum of double_pendulum_angles.yaml in Cartesian coordinates (y up): two
# point masses, gravity as a potential, the two rod lengths as holonomic constraints.
cdyn: 1
name: double_pendulum_cartesian
description: double pendulum in Cartesian coordinates with length constraints
coordinates: [x1, y1, x2, y2]
parameters:
  m1: 1
  m2: 1.5
  l1: 1
  l2: 0.8
  g: 9.81
  th10: 0.5
  th20: -0.3
  w10: 0.2
  w20: 0
mass: [m1, m1, m2, m2]
potential: m1*g*y1 + m2*g*y2
constraints:
  holonomic:
    - x1**2 + y1**2 - l1**2
    - (x2 - x1)**2 + (y2 - y1)**2 - l2**2
initial:
  q:
    x1: l1*sin(th10)
    y1: -l1*cos(th10)
    x2: l1*sin(th10) + l2*sin(th20)
    y2: -l1*cos(th10) - l2*cos(th20)
  q_dot:
    x1: l1*cos(th10)*w10
    y1: l1*sin(th10)*w10
    x2: l1*cos(th10)*w10 + l2*cos(th20)*w20
    y2: l1*sin(th10)*w10 + l2*sin(th20)*w20
simulate:
  t_end: 10
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 1001
