# Case 6c of the stiff/extreme study: Example 6C's Pfaffian pair plus its integrals.
# What it tests: Example 6C (Eq. 97): psi_1 = y_dot - y*x_dot - z_dot and
#   psi_2 = y*x_dot - z_dot are integrable; their integrals y = d1*exp(2x) and
#   y - 2z = d2 are added as holonomic constraints. m = 4 rows in n = 3 coordinates,
#   rank 2 on the manifold (at t = 0 the rows are [-1, 1, 0], [0, 1, -2],
#   [-0.5, 1, -1], [0.5, 0, -1]: r3 = (r1 + r2)/2, r4 = (r2 - r1)/2), rank 3 off it.
# Parameters: Example 6C's (alpha = 1, a = 0.2, b = 0.5, c = 0.3, r = 0.1).
# Expected behaviour: the motion of specs/paper/ex06c, which every method now follows
#   (rank 2 kept from the start; README, findings F5, F7). Before issue #5's fix DOP853
#   stopped at t = 0.0125 ("the acceleration is not finite" after q ~ 1e13) and the
#   Python-backend runs spent minutes in the symbolic pseudo-inverse of the 4x4 Gram
#   matrix for the Jacobian (now assembled from derivatives of M, Q, A, b).
cdyn: 1
name: redundant_dependent_ex06c
description: "Example 6C's integrable Pfaffian pair plus the two holonomic integrals (m = 4, rank 2)"
coordinates: [x, y, z]
parameters:
  alpha: 1
  a: 0.2         # x(0)
  b: 0.5         # y(0), != 0
  c: 0.3         # z(0)
  r: 0.1         # z_dot(0)
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  holonomic:
    - "y - b*exp(2*(x - a))"             # Eq. (97), phi_1 (d1 = exp(-2a)*b)
    - "y - 2*z - (b - 2*c)"              # Eq. (97), phi_2 (d2 = b - 2c)
  nonholonomic:
    - "y_dot - y*x_dot - z_dot"          # psi_1
    - "y*x_dot - z_dot"                  # psi_2
initial:
  q: {x: a, y: b, z: c}
  q_dot: {z: r}
simulate: {t_end: 20, method: DOP853, rtol: 1e-10, atol: 1e-12, max_wall_time: 120}
output: {samples: 201}
