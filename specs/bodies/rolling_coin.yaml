# A coin (uniform thin disk, radius a, mass m: A = m a^2/4 about a diameter, C = m a^2/2
# about its axis, the body z axis) rolling without slipping on the floor z = 0, with its
# true rotation. The contact point P is the lowest point of the rim: with e3 = (R13, R23,
# R33) the axis in the world frame, P = G - a k, k = (e_z - R33 e3) / sqrt(1 - R33^2)
# (undefined when the coin lies flat). Height: G_z = a sqrt(1 - R33^2); rolling: the x and
# y rows of v_G + omega x (P - G) = 0 (its z row is the height's derivative).
# (z = -a sqrt(1 - R33^2) also solves the squared height row: the start is above.)
# The start is the gyroscopic steady circle: the axis tilted by alpha above the
# horizontal, leaning into the turn, precessing at Omega about the vertical; the centre
# circles the origin at the radius
#   R_G = (2/3) (g tan(alpha) / Omega^2 - a sin(alpha) / 4)
# (Newton-Euler for the steady motion: tests/bodies/test_rolling.py).
cdyn: 1
name: rolling_coin
description: coin rolling on the floor in its gyroscopic steady circle
parameters:
  m: 1
  a: 0.1
  g: 9.81
  alpha: 0.3
  Omega: 3
  R_G: 2*(g*tan(alpha)/Omega**2 - a*sin(alpha)/4)/3
bodies:
  disk:
    mass: m
    inertia: [m*a**2/4, m*a**2/4, m*a**2/2]
    position: free
    draw: {disk: {radius: a, thickness: a/10}}   # cdyn animate: the coin
    initial:
      orientation: {axis: [0, 1, 0], angle: pi/2 - alpha}
      position: [R_G, 0, a*cos(alpha)]
      velocity: [0, Omega*R_G, 0]
      # precession Omega about the vertical, spin -Omega (R_G + a sin(alpha)) / a
      omega: [-Omega*(R_G + a*sin(alpha))/a*cos(alpha), 0,
              Omega - Omega*(R_G + a*sin(alpha))/a*sin(alpha)]
potential: m*g*disk_cz
# Written as polynomials: the height squared, and the rolling rows multiplied by
# sqrt(1 - R33^2) = G_z / a (nonzero while the coin stands), so k's square root is gone:
#   G_z v_G - a^2 omega x (e_z - R33 e3) = 0
constraints:
  holonomic:
    - disk_z**2 - a**2*(1 - disk_R33**2)
  nonholonomic:
    - disk_z*disk_vx - a**2*(disk_wy*(1 - disk_R33**2) + disk_wz*disk_R33*disk_R23)
    - disk_z*disk_vy + a**2*(disk_wz*disk_R33*disk_R13 + disk_wx*(1 - disk_R33**2))
simulate:
  t_end: 5
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 1001
