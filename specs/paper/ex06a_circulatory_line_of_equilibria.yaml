# Udwadia & Bulatovic, Example 6A: Eqs. (92)-(94).
# Unconstrained system (92) with a circulatory force in (x, y) and z'' = -1 (no
#   equilibria), under the nonholonomic constraint psi = y_dot - z*x_dot - z_dot
#   (Eq. 93). The constrained system has the line of nonisolated equilibria
#   x = 1/alpha, z = alpha*y (text after Eq. 94).
# Checked: Eq. (5) with this spec reproduces Eq. (94) and its equilibrium line
#   exactly (scratch sympy). No corrections needed.
# Parameters: alpha != 0 is not given a value in the paper; alpha = 1 chosen.
# Initial data: Eq. (94), x(0) = a, y(0) = b, z(0) = c, x_dot(0) = p,
#   z_dot(0) = r; y_dot(0) = c*p + r is solved. Values chosen: a start at
#   rest next to the equilibrium point (1/alpha, 0.5, 0.5*alpha) of the line.
cdyn: 1
name: ex06a
description: "Example 6A, Eqs. (92)-(94): circulatory system without equilibria acquires a line of nonisolated equilibria x = 1/alpha, z = alpha*y under y_dot = z*x_dot + z_dot"
coordinates: [x, y, z]
parameters:
  alpha: 1       # chosen, alpha != 0
  a: 1.1         # x(0), chosen (equilibrium line: x = 1/alpha)
  b: 0.5         # y(0), chosen
  c: 0.5         # z(0), chosen (equilibrium line: z = alpha*y)
  p: 0           # x_dot(0), chosen
  r: 0           # z_dot(0), chosen
forces: ["-alpha*y", "alpha*x", "-1"]
constraints:
  nonholonomic:
    - "y_dot - z*x_dot - z_dot"          # Eq. (93)
initial:
  q: {x: a, y: b, z: c}
  q_dot: {x: p, z: r}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
equilibria:
  bounds: {x: [-3, 3], y: [-3, 3], z: [-3, 3]}   # contains a stretch of the line x = 1/alpha, z = alpha*y
