# Udwadia & Bulatovic, Example 5: Eqs. (84)-(91), conservative case
#   delta_x = delta_y = delta_z = 0, V = (a_x*x**2 + a_y*y**2 + a_z*z**2)/2,
#   f(z) = sin(z) (Eq. 91), constraint psi = y_dot - alpha*f(z)*x_dot (Eq. 85).
# Corrections (printed intermediate results; the spec uses Eq. (85) as stated):
#   * The constraint matrix after Eq. (85) prints A = [-alpha*f'(z), 1, 0];
#     differentiating Eq. (85) gives A = [-alpha*f(z), 1, 0],
#     b = alpha*f'(z)*x_dot*z_dot. Correspondingly, in Eq. (86) f'(z) must read
#     f(z) in Delta = 1 + alpha**2*f(z)**2, in y_dot(0) = alpha*p*f(c) and in
#     the factors multiplying the V-bar terms (row 1: alpha*f*Vbar_y +
#     alpha**2*f*f'*x_dot*z_dot; row 2: -alpha*(f*Vbar_x + alpha*f**2*Vbar_y -
#     f'*x_dot*z_dot)); likewise Eq. (88) should contain alpha**2*f(z)**2*x_dot**2.
#     Evidence: Eq. (91) itself has Delta = 1 + alpha**2*sin(z)**2, and Eq. (155)
#     of Example 9C prints exactly this f/f' placement.
#   * Eq. (91), second row, prints -alpha*[a_x*x*sin(z) + a_y*y*sin(z)**2 -
#     cos(z)*x_dot*z_dot]/Delta; Eq. (5) gives an extra factor alpha on the a_y
#     term: -alpha*[a_x*x*sin(z) + alpha*a_y*y*sin(z)**2 - cos(z)*x_dot*z_dot]/Delta
#     (the two agree only for alpha = 1). Rows 1 and 3 of Eq. (91) are reproduced
#     exactly (scratch sympy). The printed y_dot(0) = "apc" reads alpha*p*sin(c).
# Parameters: the paper gives no values. Chosen: a_x = 1, a_y = 2, a_z = 3 and
#   alpha = 2 (alpha != 0; alpha != 1 so that the Eq. (91) correction matters).
#   The damping of Eq. (84) is kept as parameters, set to 0 as in the text, so
#   that V is a true potential and `energy` (Eq. 89) is an invariant.
# Initial data: Eq. (91), x(0) = a, y(0) = b, z(0) = c, x_dot(0) = p,
#   z_dot(0) = r (values chosen); y_dot(0) = alpha*p*sin(c) is solved.
cdyn: 1
name: ex05
description: "Example 5, Eqs. (84)-(91): particle in the potential (a_x*x**2 + a_y*y**2 + a_z*z**2)/2 with nonholonomic constraint y_dot = alpha*sin(z)*x_dot; energy (89) conserved though no Lagrangian by substitution"
coordinates: [x, y, z]
parameters:
  a_x: 1         # chosen
  a_y: 2         # chosen
  a_z: 3         # chosen
  alpha: 2       # chosen, alpha != 0
  delta_x: 0     # conservative case of the text
  delta_y: 0
  delta_z: 0
  a: 1           # x(0), chosen
  b: 0.5         # y(0), chosen
  c: 0.5         # z(0), chosen
  p: 0.5         # x_dot(0), chosen
  r: 0.5         # z_dot(0), chosen
potential: "(a_x*x**2 + a_y*y**2 + a_z*z**2)/2"
forces: ["-delta_x*x_dot", "-delta_y*y_dot", "-delta_z*z_dot"]
constraints:
  nonholonomic:
    - "y_dot - alpha*sin(z)*x_dot"       # Eq. (85) with f(z) = sin(z)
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
