# Udwadia & Bulatovic, Example 9C: Eqs. (154)-(166).
# Nonlinear damped system: Eq. (84) with V_x = a_x*x + b_x*x**3, V_y = a_y*y,
#   V_z = a_z*z + b_z*z**3 (Eq. 154), under psi = y_dot - alpha*f(z)*x_dot
#   (Eq. 85). Equilibria (156): z*(a_z + b_z*z**2) = 0 and
#   x*(a_x + b_x*x**2) + alpha*a_y*f(z)*y = 0; char. polynomial (157)-(158).
# Choice of f: the paper keeps f general; f(z) = sin(z) is chosen (as in
#   Example 5), so f(0) = 0 (cases 1a, 1b: lines at z = 0) and
#   f(z*) = sin(+-1) != 0 (case 2c: curves (166) in the planes z = z*).
# Correction/consistency: the constraint is psi = y_dot - alpha*f(z)*x_dot as
#   stated in Eq. (85) and recalled in 9C (the f/f' misprints of Eq. (86) do
#   not occur in Eq. (155)). The text before Eq. (155) says "using Eq. (85)";
#   it means Eq. (5). Checked: Eq. (5) with this spec reproduces Eq. (155)
#   exactly and the characteristic polynomial (157)-(158) on the equilibrium
#   lines z = 0, x in {0, +-sqrt(-a_x/b_x)} and on the curves at z = z*
#   (scratch sympy).
# Parameters: the paper only requires all a's, b's, delta's and alpha nonzero.
#   Chosen (bounded double wells in x and z): a_x = -1, b_x = 1, a_y = 1,
#   a_z = -1, b_z = 1, delta_x = 0.5, delta_y = 0.3, delta_z = 0.5, alpha = 0.8.
#   Then x* = +-1, z* = +-1; at z = 0: g1 = a_z < 0, every equilibrium
#   conditionally unstable; at z = z*: g1 = -2*a_z > 0 and, since b_x > 0 and
#   a_x + alpha**2*a_y*sin(1)**2 = -0.547 <= 0, the points of the curves (166)
#   with |x| > h_i = 0.427 are conditionally stable, |x| < h_i unstable.
#   Nonconservative (damped): V is folded into the forces.
# Initial data: Eq. (155), x(0) = a, y(0) = b, z(0) = c, x_dot(0) = p,
#   z_dot(0) = r (chosen); y_dot(0) = alpha*p*sin(c) is solved.
cdyn: 1
name: ex09c
description: "Example 9C, Eqs. (154)-(166): nonlinear damped system with y_dot = alpha*sin(z)*x_dot; lines and curves of nonisolated equilibria in the planes z = 0, z = +-1"
coordinates: [x, y, z]
parameters:
  a_x: -1        # chosen, nonzero
  b_x: 1         # chosen, nonzero
  a_y: 1         # chosen, nonzero
  a_z: -1        # chosen, nonzero
  b_z: 1         # chosen, nonzero
  delta_x: 0.5   # chosen, nonzero
  delta_y: 0.3   # chosen, nonzero
  delta_z: 0.5   # chosen, nonzero
  alpha: 0.8     # chosen, nonzero
  a: 0.5         # x(0), chosen
  b: 0.2         # y(0), chosen
  c: 0.8         # z(0), chosen
  p: 0.3         # x_dot(0), chosen
  r: 0.1         # z_dot(0), chosen
forces:
  - "-a_x*x - b_x*x**3 - delta_x*x_dot"
  - "-a_y*y - delta_y*y_dot"
  - "-a_z*z - b_z*z**3 - delta_z*z_dot"
constraints:
  nonholonomic:
    - "y_dot - alpha*sin(z)*x_dot"       # Eq. (85) with f(z) = sin(z)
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
  bounds: {x: [-2, 2], y: [-3, 3], z: [-2, 2]}   # planes z = 0, +-1; lines x = 0, +-1
