# Udwadia & Bulatovic, Example 10A: Eqs. (167)-(170).
# Correction: Eq. (167) prints y'' = x - y_dot. The spec uses
#   y'' = -x - y_dot. Evidence: Eq. (5) with y'' = -x - y_dot and the constraint
#   psi = y_dot - z*x_dot - z_dot reproduces Eq. (168) term by term, the
#   equilibrium line L: x = -1, y = -z, and the characteristic polynomial
#   (169), lambda**2*[lambda**4 + 2*lambda**3 + (1 + beta/Delta)*lambda**2 +
#   (beta/Delta)*lambda + 2/Delta], Delta = beta**2 + 2, exactly (scratch sympy).
#   With the printed +x, Eq. (5) differs from Eq. (168) by 2*x*z/Delta,
#   2*x*(z**2 + 1)/Delta and 2*x/Delta in the three rows.
# The unconstrained system has no equilibria (z'' = -1 - z_dot). On L, the
#   points with z > beta* ~ 3.56789 are conditionally stable, those with
#   z < beta* conditionally unstable (Eq. 170).
# Initial data: not given in the paper; x(0) = a, y(0) = b, z(0) = c,
#   x_dot(0) = p, z_dot(0) = r chosen as a small perturbation of the point
#   (-1, -5, 5) of L (stable part); y_dot(0) = c*p + r is solved. Horizon
#   100 s: the approach to L is slow and oscillatory at z ~ 5.
cdyn: 1
name: ex10a
description: "Example 10A, Eqs. (167)-(170): damped system without equilibria gains the line x = -1, y = -z of nonisolated equilibria under y_dot = z*x_dot + z_dot; stable for z > 3.568"
coordinates: [x, y, z]
parameters:
  a: -0.9        # x(0), chosen (L: x = -1)
  b: -5          # y(0), chosen (L: y = -z)
  c: 5           # z(0), chosen (> beta* ~ 3.568)
  p: 0.1         # x_dot(0), chosen
  r: 0           # z_dot(0), chosen
forces: ["y - x_dot", "-x - y_dot", "-1 - z_dot"]     # Eq. (167), y row corrected
constraints:
  nonholonomic:
    - "y_dot - z*x_dot - z_dot"          # psi of Example 10A
initial:
  q: {x: a, y: b, z: c}
  q_dot: {x: p, z: r}
simulate:
  t_end: 100
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 5001
equilibria:
  bounds: {x: [-3, 1], y: [-10, 10], z: [-10, 10]}   # L for -10 <= z <= 10, across beta* ~ 3.568
