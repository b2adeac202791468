# Udwadia & Bulatovic, Example 10B: Eq. (171).
# The unconstrained system (167) of Example 10A under the constraint
#   psi = y_dot - z*x_dot - z_dot**2, nonlinear in z_dot (as stated twice in
#   the text). At rest z'' = -1, so the constrained system has no equilibria.
# Correction, as in ex10a: Eq. (167) prints y'' = x - y_dot; the spec uses
#   y'' = -x - y_dot, the reading that reproduces Eqs. (168)-(169) of 10A
#   ("we consider the unconstrained system (167) again").
# Caveat (paper inconsistent): the printed Eq. (171), including its
#   Delta = 1 + z**2 + z_dot**2, is reproduced exactly by Eq. (5) only with the
#   PRINTED y'' = x - y_dot AND the constraint y_dot - z*x_dot - z_dot**2/2.
#   With the stated constraint (z_dot**2) Eq. (5) gives Delta = 1 + z**2 +
#   4*z_dot**2. This spec keeps the stated constraint and the corrected (167),
#   so it does not reproduce Eq. (171) term by term; it does reproduce the
#   printed conclusion (z'' = -1 at rest, hence no equilibrium points), which
#   holds for all four readings. To reproduce Eq. (171) exactly, use
#   forces ["y - x_dot", "x - y_dot", "-1 - z_dot"] and the constraint
#   "y_dot - z*x_dot - z_dot**2/2".
# Initial data: not given in the paper; x(0) = a, y(0) = b, z(0) = c,
#   x_dot(0) = p, z_dot(0) = r chosen (same positions as ex10a);
#   y_dot(0) = c*p + r**2 is solved.
cdyn: 1
name: ex10b
description: "Example 10B, Eq. (171): Example 10A system under y_dot = z*x_dot + z_dot**2 (nonlinear in z_dot); the constrained system has no equilibria"
coordinates: [x, y, z]
parameters:
  a: -0.9        # x(0), chosen
  b: -5          # y(0), chosen
  c: 5           # z(0), chosen
  p: 0.1         # x_dot(0), chosen
  r: 0           # z_dot(0), chosen
forces: ["y - x_dot", "-x - y_dot", "-1 - z_dot"]     # Eq. (167), y row corrected
constraints:
  nonholonomic:
    - "y_dot - z*x_dot - z_dot**2"       # psi of Example 10B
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
  bounds: {x: [-3, 1], y: [-10, 10], z: [-10, 10]}   # same box as ex10a; a search should find none
