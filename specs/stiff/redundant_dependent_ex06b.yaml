# Case 6b of the stiff/extreme study: a dependent set (Example 6B plus its integral).
# What it tests: Example 6B (Eqs. 95-96): z - x**2 = 0 and y_dot - z*x_dot - z_dot = 0,
#   plus the holonomic constraint they imply, Eq. (96): y - x**3/3 - x**2 - d = 0 with
#   d = b - a**3/3 - a**2. On the constraint manifold the three rows of A,
#   [-2x, 0, 1], [-x**2 - 2x, 1, 0], [-z, 1, -1], are dependent (rank 2 < m = 3);
#   off it (drift, or a Runge-Kutta stage state) they are not: sigma_3 of A is of the
#   size of the drift. So rank A is 2 only on the manifold, unlike redundant_duplicate.
# Parameters: Example 6B's (alpha = 1, a = 0.5, b = 0.5, p = 0.2).
# Expected behaviour: the motion must equal that of specs/paper/ex06b (same settings,
#   rtol 1e-10, atol 1e-12). Since issue #5's fix the rank found at the start (2) is
#   kept: drift-sized singular values beyond it are dropped (README, finding F5), so
#   every method follows Example 6B. Before: RK45 and LSODA reported "ok" with an O(1)
#   wrong trajectory (once the drift exceeded 1e-10*|A| the SVD path saw rank 3, no
#   degree of freedom, and ignored the forces), and Radau/BDF stopped at t = 0 (the
#   analytic Jacobian, then from the symbolic K^-1, was 0/0 on the manifold).
cdyn: 1
name: redundant_dependent_ex06b
description: "Example 6B plus its implied holonomic constraint (rank 2 of 3 on the manifold only)"
coordinates: [x, y, z]
parameters:
  alpha: 1
  a: 0.5         # x(0)
  b: 0.5         # y(0)
  p: 0.2         # x_dot(0)
  d: b - a**3/3 - a**2
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  holonomic:
    - "z - x**2"                          # Eq. (95), phi_1
    - "y - x**3/3 - x**2 - d"             # Eq. (96), implied by the other two
  nonholonomic:
    - "y_dot - z*x_dot - z_dot"           # Eq. (95), psi_1
invariants:
  d_inv: y - x**3/3 - x**2
initial:
  q: {x: a, y: b}
  q_dot: {x: p}
simulate: {t_end: 20, method: DOP853, rtol: 1e-10, atol: 1e-12, max_wall_time: 120}
output: {samples: 201}
