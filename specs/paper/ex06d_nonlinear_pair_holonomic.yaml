# Udwadia & Bulatovic, Example 6D: Eq. (98).
# The unconstrained system (92) ("like the one in Eq. (92)" as in 6B, 6C) under
#   two constraints that are each nonlinear in the velocities,
#   psi_1 = x_dot - y_dot*z_dot - x_dot*z_dot and
#   psi_2 = y_dot + y_dot*z_dot + x_dot*z_dot. Their sum gives x_dot = -y_dot and
#   then x_dot = y_dot = 0: the set is holonomic (x = const, y = const,
#   monitored as invariants x_inv, y_inv); z falls freely (z'' = -1).
#   On x_dot = y_dot = 0 the constraint matrix [[1 - z_dot, -z_dot, 0],
#   [z_dot, 1 + z_dot, 0]] has rank 2 for every z_dot.
# No printed equation of motion to compare. No corrections needed.
# Parameters: alpha = 1 chosen (as in ex06a).
# Initial data: x(0) = a, y(0) = b, z(0) = c, z_dot(0) = r chosen;
#   x_dot(0) = y_dot(0) = 0 are solved from the constraints (unique solution).
cdyn: 1
name: ex06d
description: "Example 6D, Eq. (98): two nonholonomic constraints nonlinear in the velocities that together are holonomic (x and y constant)"
coordinates: [x, y, z]
parameters:
  alpha: 1       # chosen, alpha != 0
  a: 0.2         # x(0), chosen
  b: 0.5         # y(0), chosen
  c: 0.3         # z(0), chosen
  r: 0.1         # z_dot(0), chosen
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  nonholonomic:
    - "x_dot - y_dot*z_dot - x_dot*z_dot"    # Eq. (98), psi_1
    - "y_dot + y_dot*z_dot + x_dot*z_dot"    # Eq. (98), psi_2
invariants:
  x_inv: x
  y_inv: y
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
