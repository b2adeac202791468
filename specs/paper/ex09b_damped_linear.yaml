# Udwadia & Bulatovic, Example 9B: Eqs. (151)-(153).
# The damped linear system of Example 5 (Eq. 84 with V_x = a_x*x, V_y = a_y*y,
#   V_z = a_z*z, Eq. 151) under the constraint (85) with f(z) = z, alpha = 1:
#   psi = y_dot - z*x_dot (Eq. 152). Equilibria: the line L, x = z = 0, y free;
#   characteristic polynomial lambda**2*(lambda**2 + delta_x*lambda + a_x)*
#   (lambda**2 + delta_z*lambda + a_z): every point of L is conditionally stable.
# Checked: Eq. (5) with this spec reproduces Eq. (153) and the characteristic
#   polynomial exactly (scratch sympy). No corrections needed.
# Parameters: the paper requires a_x, a_z, delta_x, delta_z > 0 and leaves
#   a_y, delta_y free. Chosen: a_x = 1, a_z = 2, delta_x = 0.5, delta_z = 0.4,
#   and a_y = -1, delta_y = -0.1 (negative, so the unconstrained system is
#   unstable while the constrained one stays stable, as the text remarks).
#   The damping makes the system nonconservative, so V is folded into the
#   forces (no `potential`, whose energy would not be invariant).
# Initial data: x(0) = a, y(0) = b, z(0) = c, x_dot(0) = p, z_dot(0) = r
#   (values chosen, near L); y_dot(0) = c*p is solved from the constraint.
cdyn: 1
name: ex09b
description: "Example 9B, Eqs. (151)-(153): damped linear system with y_dot = z*x_dot; line of conditionally stable nonisolated equilibria, stable even when the unconstrained system is not"
coordinates: [x, y, z]
parameters:
  a_x: 1         # chosen, > 0
  a_y: -1        # chosen (free; negative: unconstrained system unstable)
  a_z: 2         # chosen, > 0
  delta_x: 0.5   # chosen, > 0
  delta_y: -0.1  # chosen (free)
  delta_z: 0.4   # chosen, > 0
  alpha: 1       # Eq. (152): alpha = 1, f(z) = z
  a: 0.3         # x(0), chosen
  b: 0.5         # y(0), chosen
  c: 0.2         # z(0), chosen
  p: 0.1         # x_dot(0), chosen
  r: -0.1        # z_dot(0), chosen
forces: ["-a_x*x - delta_x*x_dot", "-a_y*y - delta_y*y_dot", "-a_z*z - delta_z*z_dot"]
constraints:
  nonholonomic:
    - "y_dot - alpha*z*x_dot"            # Eq. (152)
initial:
  q: {x: a, y: b, z: c}
  q_dot: {x: p, z: r}
simulate:
  t_end: 40
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 4001
equilibria:
  bounds: {x: [-2, 2], y: [-3, 3], z: [-2, 2]}   # a stretch of the line L (x = z = 0)
