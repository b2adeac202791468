# Case 6d of the stiff/extreme study: Example 6D's velocity-nonlinear pair plus its integrals.
# What it tests: Example 6D (Eq. 98): psi_1 = x_dot - y_dot*z_dot - x_dot*z_dot and
#   psi_2 = y_dot + y_dot*z_dot + x_dot*z_dot force x_dot = y_dot = 0; the implied
#   holonomic constraints x = a and y = b are added. Rows of A on the motion:
#   [1, 0, 0], [0, 1, 0], [1 - z_dot, -z_dot, 0], [z_dot, 1 + z_dot, 0]: rank 2 < m = 4.
#   Off the motion the third column of the psi rows is -(x_dot + y_dot), so the
#   dependency is broken only by the velocity drift, which stays < 1e-10*|A| here:
#   unlike 6B/6C the numerical rank stays 2.
# Parameters: Example 6D's (alpha = 1, a = 0.2, b = 0.5, c = 0.3, r = 0.1).
# Expected behaviour: x = a, y = b, z = c + r*t - t**2/2 (z'' = -1), as specs/paper/ex06d;
#   measured: all methods match ex06d to <= 5e-10.
cdyn: 1
name: redundant_dependent_ex06d
description: "Example 6D's nonlinear pair plus the holonomic constraints x = a, y = b (m = 4, rank 2)"
coordinates: [x, y, z]
parameters:
  alpha: 1
  a: 0.2
  b: 0.5
  c: 0.3
  r: 0.1
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  holonomic:
    - "x - a"
    - "y - b"
  nonholonomic:
    - "x_dot - y_dot*z_dot - x_dot*z_dot"    # Eq. (98), psi_1
    - "y_dot + y_dot*z_dot + x_dot*z_dot"    # Eq. (98), psi_2
initial:
  q: {x: a, y: b, z: c}
  q_dot: {z: r}
simulate: {t_end: 20, method: DOP853, rtol: 1e-10, atol: 1e-12, max_wall_time: 120}
output: {samples: 201}
