# Udwadia & Bulatovic, Example 7: Eqs. (99)-(101).
# Linear nonconservative system q'' + K*q = 0 with K = [[7, 14, 8], [-1, 0, 0],
#   [0, -1, 0]] (Eq. 99) under the nonholonomic constraint
#   psi = x_dot - y*z_dot (Eq. 100).
# Corrections:
#   * Eq. (99) prints K multiplying the velocity vector [x_dot, y_dot, z_dot];
#     it multiplies the positions [x, y, z]. Evidence: the text calls K the
#     stiffness matrix, multiplying [x, y, z], with eigenvalues {1, 2, 4}
#     (char. polynomial l**3 - 7*l**2 + 14*l - 8, confirmed), and Eq. (101)
#     (e.g. y'' = x, terms -14*y**3 - 7*x*y**2 - 8*y**2*z) is reproduced by Eq. (5)
#     only with K*q; with K*q_dot it is not.
#     So Q = -K*q = [-(7*x + 14*y + 8*z), x, y].
#   * Eq. (101), first row, prints "... + y*z_dot" in the numerator; Eq. (5)
#     gives "+ y_dot*z_dot" (b = y_dot*z_dot). Rows 2 and 3 are reproduced
#     exactly (scratch sympy).
# Initial data: Eq. (101), x(0) = a, y(0) = b, z(0) = c, y_dot(0) = q,
#   z_dot(0) = r; x_dot(0) = b*r is solved. The paper gives no values. Chosen:
#   a perturbation of the equilibrium point (0, 1, 1/8 - 7/4) of the line L of
#   Example 11; starts near the origin leave it (the constraint destabilises
#   the origin, Example 11(a)) and grow large within 20 s. The stability
#   analysis of this same constrained system is Example 11 (ex11).
cdyn: 1
name: ex07
description: "Example 7, Eqs. (99)-(101): stable linear nonconservative system (stiffness eigenvalues 1, 2, 4) under the nonholonomic constraint x_dot = y*z_dot"
coordinates: [x, y, z]
parameters:
  a: 0.05        # x(0), chosen
  b: 1           # y(0), chosen
  c: -1.5        # z(0), chosen (L: z = 1/8 - 7*y/4 = -1.625)
  q: 0.1         # y_dot(0), chosen
  r: 0.1         # z_dot(0), chosen
forces: ["-(7*x + 14*y + 8*z)", "x", "y"]
constraints:
  nonholonomic:
    - "x_dot - y*z_dot"                  # Eq. (100)
initial:
  q: {x: a, y: b, z: c}
  q_dot: {y: q, z: r}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
