# Udwadia & Bulatovic, Example 11 (second part): Eqs. (174)-(183), Remark 4.
# The system of Example 7 (Eq. 99) under the holonomic constraint
#   phi = 15*y + 8*z = 0 and the nonholonomic constraint psi = x_dot - y*z_dot
#   (Eq. 174). Adding phi restores the (conditional) stability of the origin.
# Corrections:
#   * Eq. (99): K multiplies [x, y, z], not the velocities (see ex07).
#   * Eq. (175) as printed does not follow from Eq. (5): its velocity-dependent
#     terms are garbled (e.g. row 1 ends "... + 15*y**2 - (289/8)*y**2" where
#     Eq. (5) gives "+ 15*y**2 + (289/15)*y_dot*z_dot" inside the bracket
#     15/(289 + 225*y**2)*[...]; rows 2-3 likewise need "+ 15*y*y_dot*z_dot"
#     instead of "- (225/8)*y**2"). The spec states the constraints (174) as
#     printed. Evidence that these are right: with them Eq. (5) reproduces the
#     equilibrium set (177) (z = -15*y/8, x = 15*y*(1 + y)/(8 + 105*y)) and the
#     characteristic equation (178),
#     l**4*[l**2 + ((8 + 105*y)**3 + 6208)/(7*(289 + 225*y**2)*(8 + 105*y))],
#     exactly (scratch sympy). Eq. (181) as printed is also garbled (one row
#     missing); it is not used here.
# Invariant: F = x + 15*y**2/16 (Eq. 183) is a first integral on the
#   constraint manifold (176).
# Initial data: on the manifold (176): x(0) = a, y(0) = b, y_dot(0) = q chosen
#   (near the origin); z(0) = -15*b/8, z_dot(0) = -15*q/8 and
#   x_dot(0) = y(0)*z_dot(0) are solved from the constraints.
# Equilibria: the two branches of the hyperbola x = 15*y*(1 + y)/(8 + 105*y),
#   z = -15*y/8 (y != -8/105); the box contains the origin and the unstable
#   stretch D1 = (-4*(2 + 97**(1/3))/105, -8/105) = (-0.2633, -0.0762), Eq. (179).
cdyn: 1
name: ex11_holonomic
description: "Example 11, Eqs. (174)-(183): Example 7 system under 15*y + 8*z = 0 and x_dot = y*z_dot; equilibria on a hyperbola, stability of the origin restored"
coordinates: [x, y, z]
parameters:
  a: 0.05        # x(0), chosen
  b: 0.1         # y(0), chosen
  q: 0           # y_dot(0), chosen
forces: ["-(7*x + 14*y + 8*z)", "x", "y"]
constraints:
  holonomic:
    - "15*y + 8*z"                       # Eq. (174), phi
  nonholonomic:
    - "x_dot - y*z_dot"                  # Eq. (174), psi
invariants:
  F: x + 15*y**2/16                      # Eq. (183)
initial:
  q: {x: a, y: b}
  q_dot: {y: q}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
equilibria:
  bounds: {x: [-2, 2], y: [-2, 2], z: [-4, 4]}
