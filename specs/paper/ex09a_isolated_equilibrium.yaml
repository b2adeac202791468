# Udwadia & Bulatovic, Example 9A: Eqs. (148)-(150).
# The system x'' = 0, y'' = 1, z'' = 0 (Eq. 148; no equilibria) under the
#   nonholonomic constraint psi = y_dot - (x**2 + y**2 + z**2)*x_dot (Eq. 149).
#   The constrained system has a single isolated equilibrium, the origin, at
#   which the linearisation has all six eigenvalues zero (lambda**6 = 0).
# Checked: Eq. (5) with this spec reproduces Eq. (150) and lambda**6 exactly
#   (scratch sympy). No corrections needed.
# Initial data: x(0) = a, y(0) = b, z(0) = c, x_dot(0) = p, z_dot(0) = r
#   (values chosen, near the origin); y_dot(0) = (a**2 + b**2 + c**2)*p is
#   solved from the constraint.
cdyn: 1
name: ex09a
description: "Example 9A, Eqs. (148)-(150): nonholonomic system with a single isolated (unstable) equilibrium at the origin whose linearisation is lambda**6 = 0"
coordinates: [x, y, z]
parameters:
  a: 0.1         # x(0), chosen
  b: 0.1         # y(0), chosen
  c: 0.1         # z(0), chosen
  p: 0           # x_dot(0), chosen
  r: 0.01        # z_dot(0), chosen (z = c + r*t grows: the origin is unstable)
forces: ["0", "1", "0"]
constraints:
  nonholonomic:
    - "y_dot - (x**2 + y**2 + z**2)*x_dot"   # Eq. (149)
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
  bounds: {x: [-2, 2], y: [-2, 2], z: [-2, 2]}   # the only equilibrium is the origin
