# A homogeneous ball (radius r, J = 2 m r^2 / 5) rolling without slipping on a turntable
# that spins at the rate Omega about the vertical z axis through the origin, with its
# true rotation (a unit quaternion) and a rolling constraint: the ball's point in contact,
# at -r e_z from the centre, moves with the table under it, Omega e_z x (x, y, 0):
#   v_c + omega x (0, 0, -r) = (-Omega y, Omega x, 0)   (x and y rows; z: the height r)
# Closed form: the centre's velocity turns at the rate 2 Omega / 7, so the centre circles
# at that rate (tests/bodies/test_rolling.py).
cdyn: 1
name: ball_on_turntable
description: ball rolling on a spinning turntable (true rotation, rolling constraint)
parameters:
  m: 1
  r: 0.1
  Omega: 3
  x0: 0.5
  v0: 0.2
bodies:
  ball:
    mass: m
    inertia: [2*m*r**2/5, 2*m*r**2/5, 2*m*r**2/5]
    position: free
    draw: {sphere: r}   # cdyn animate: its great circles turn with it
    initial:
      position: [x0, 0, r]
      velocity: [0, v0, 0]
      # rolling at the start: omega_x = (Omega x - v_y) / r, omega_y = (v_x + Omega y) / r
      omega: [(Omega*x0 - v0)/r, 0, 0]
constraints:
  holonomic:
    - ball_z - r
  nonholonomic:
    - ball_vx - r*ball_wy + Omega*ball_y
    - ball_vy + r*ball_wx - Omega*ball_x
simulate:
  t_end: 10
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 1001
