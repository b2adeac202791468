# Udwadia & Bulatovic, Example 6C: Eq. (97) and the initial data after it.
# The unconstrained system (92) under the two Pfaffian constraints
#   psi_1 = y_dot - y*x_dot - z_dot = 0 and psi_2 = y*x_dot - z_dot = 0,
#   which integrate to the holonomic set (97): y = d1*exp(2*x) and
#   y - 2*z = d2, with d1 = exp(-2*a)*b, d2 = b - 2*c. Monitored as invariants
#   phi1 = y - d1*exp(2*x) (zero along the motion; written this way rather than
#   y*exp(-2*x), which is ill-conditioned because x decreases without bound
#   and y -> 0 for these data) and d2_inv = y - 2*z.
# No printed equation of motion to compare. No corrections needed.
# Parameters: alpha = 1 chosen (as in ex06a).
# Initial data (case b != 0 after Eq. 97): x(0) = a, y(0) = b, z(0) = c,
#   z_dot(0) = r are free; x_dot(0) = r/b and y_dot(0) = 2*r are solved from the
#   constraints. Values chosen, with b != 0.
cdyn: 1
name: ex06c
description: "Example 6C, Eq. (97): two Pfaffian nonholonomic constraints y_dot = y*x_dot + z_dot, z_dot = y*x_dot that are integrable (a holonomic set)"
coordinates: [x, y, z]
parameters:
  alpha: 1       # chosen, alpha != 0
  a: 0.2         # x(0), chosen
  b: 0.5         # y(0), chosen, b != 0
  c: 0.3         # z(0), chosen
  r: 0.1         # z_dot(0), chosen
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  nonholonomic:
    - "y_dot - y*x_dot - z_dot"          # psi_1
    - "y*x_dot - z_dot"                  # psi_2
invariants:
  phi1: y - b*exp(2*(x - a))             # Eq. (97), phi_1 with d1 = exp(-2*a)*b
  d2_inv: y - 2*z                        # Eq. (97): d2 = b - 2*c
initial:
  q: {x: a, y: b, z: c}
  q_dot: {z: r}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
