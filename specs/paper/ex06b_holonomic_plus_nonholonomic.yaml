# Udwadia & Bulatovic, Example 6B: Eqs. (95)-(96).
# The unconstrained system (92) under the holonomic constraint z - x**2 = 0 and
#   the nonholonomic constraint y_dot - z*x_dot - z_dot = 0 (Eq. 95). Together
#   they are equivalent to the two holonomic constraints (96),
#   y - x**3/3 - x**2 = d and z = x**2; d is monitored as invariant d_inv.
# No printed equation of motion to compare; Eq. (5) gives a regular system
#   (rank A = 2 everywhere). No corrections needed.
# Parameters: alpha = 1 chosen (as in ex06a).
# Initial data (text after Eq. 96): x(0) = a, y(0) = b, x_dot(0) = p are free;
#   z(0) = a**2, z_dot(0) = 2*a*p and y_dot(0) = a**2*p + 2*a*p are solved from
#   the constraints. Values chosen.
cdyn: 1
name: ex06b
description: "Example 6B, Eqs. (95)-(96): holonomic z = x**2 plus nonholonomic y_dot = z*x_dot + z_dot is a holonomic set (y - x**3/3 - x**2 = d)"
coordinates: [x, y, z]
parameters:
  alpha: 1       # chosen, alpha != 0
  a: 0.5         # x(0), chosen
  b: 0.5         # y(0), chosen
  p: 0.2         # x_dot(0), chosen
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  holonomic:
    - "z - x**2"                          # Eq. (95), phi_1
  nonholonomic:
    - "y_dot - z*x_dot - z_dot"          # Eq. (95), psi_1
invariants:
  d_inv: y - x**3/3 - x**2               # Eq. (96): d = b - a**3/3 - a**2
initial:
  q: {x: a, y: b}
  q_dot: {x: p}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
