# Udwadia & Bulatovic, Example 11 (first part): Eqs. (172)-(173), Fig. 10.
# The system of Example 7 (Eq. 99, stiffness K acting on positions) under the
#   nonholonomic constraint psi = x_dot - y*z_dot (Eq. 100); equations of
#   motion Eq. (101).
# Corrections (same as ex07):
#   * Eq. (99): K multiplies [x, y, z], not the velocities (text: stiffness
#     matrix, eigenvalues {1, 2, 4}; Eq. (101) reproduced only this way).
#   * Eq. (101), row 1: "+ y*z_dot" should read "+ y_dot*z_dot".
# Checked (scratch sympy): the equilibrium set is x = 0, y*(1 - 14*y - 8*z) = 0
#   (Eq. 172); on the line L (z = 1/8 - 7*y/4) the characteristic polynomial
#   is l**2*(l**4 + g1*l**2 + g2), g1 = y*(8 + 7*y)/(1 + y**2),
#   g2 = 14*y**2/(1 + y**2) (Eq. 173); on the z-axis it is l**6.
# Equilibria: the z-axis (x = y = 0) and L; the box contains L for
#   -2 <= y <= 18, which includes the undecidable stretch 0 < y < 16.071
#   (points a and b of Fig. 10) and part of the unstable domain D.
# Initial data: x(0) = a, y(0) = b, z(0) = c, y_dot(0) = q, z_dot(0) = r;
#   x_dot(0) = b*r is solved. Chosen: a small perturbation of the point
#   y = 2, z = 1/8 - 7/2 = -3.375 of L, inside the red (undecidable) stretch.
cdyn: 1
name: ex11
description: "Example 11, Eqs. (172)-(173), Fig. 10: Example 7 system under x_dot = y*z_dot; z-axis and line L of nonisolated equilibria, stability undecidable on part of L"
coordinates: [x, y, z]
parameters:
  a: 0.01        # x(0), chosen
  b: 2           # y(0), chosen (point of L)
  c: -3.375      # z(0) = 1/8 - 7*b/4, chosen (point of L)
  q: 0.01        # y_dot(0), chosen
  r: 0.01        # z_dot(0), chosen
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
equilibria:
  bounds: {x: [-1, 1], y: [-2, 18], z: [-32, 4]}
