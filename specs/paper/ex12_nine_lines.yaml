# Udwadia & Bulatovic, Example 12: Eqs. (184)-(189), Appendix C, Fig. 11.
# Correction: Eq. (184), third row, prints -k3*x3 - c3*x1_dot + x3**3; the spec
#   uses -c3*x3_dot. Evidence: the unconstrained characteristic polynomial
#   (187), (l**2 + c2*l + k2)*(l**2 + c1*l - 3*x1**2 + k1)*
#   (l**2 + c3*l - 3*x3**2 + k3), requires c3*x3_dot (with c3*x1_dot the last
#   factor would be l**2 - 3*x3**2 + k3), and with it Eq. (5) reproduces the
#   constrained characteristic polynomial (188)/(C8) on the equilibrium lines
#   (with -c3*x1_dot, (188) fails on the x2-axis line by -c3*l**3*(...)) and
#   the numerators F1-F3 of Eq. (C1) (Appendix C, whose printed text mixes up
#   x and x_dot in places, e.g. (C2) "x1_dot**3*(1 + x3_dot**2)" is
#   x1**3*(1 + x3_dot**2); the labels of (C6) and (C7) are swapped).
# Constraint: psi = x2_dot - (x3_dot**2 - x1_dot**2)/2 (Eq. 185), nonlinear in
#   the velocities; Eq. (5) denominator 1 + x1_dot**2 + x3_dot**2 as in (C1).
# Equilibria (C5): nine lines parallel to the x2-axis through x1 in
#   {0, +-sqrt(k1)}, x3 in {0, +-sqrt(k3)}. On the line x1 = x3 = 0 the points
#   with -c3/k2 < x2 < c1/k2 are conditionally stable (Eq. 189); all others
#   unstable.
# Parameters: the paper assumes k_i, c_i > 0 and gives no values. Chosen:
#   k1 = 1, k2 = 1, k3 = 4, c1 = 0.5, c2 = 0.3, c3 = 1, so the lines pass
#   through x1 in {0, +-1}, x3 in {0, +-2}, and the stable stretch of the
#   x2-axis line is -1 < x2 < 0.5.
# Initial data: Eq. (184), x1(0) = a, x2(0) = b, x3(0) = c, x1_dot(0) = p,
#   x3_dot(0) = r, chosen near the stable stretch; x2_dot(0) = q =
#   (r**2 - p**2)/2 is solved from the constraint.
cdyn: 1
name: ex12
description: "Example 12, Eqs. (184)-(189), App. C, Fig. 11: nonlinear damped system with velocity-quadratic constraint x2_dot = (x3_dot**2 - x1_dot**2)/2; nine lines of nonisolated equilibria"
coordinates: [x1, x2, x3]
parameters:
  k1: 1          # chosen, > 0
  k2: 1          # chosen, > 0
  k3: 4          # chosen, > 0
  c1: 0.5        # chosen, > 0
  c2: 0.3        # chosen, > 0
  c3: 1          # chosen, > 0
  a: 0.1         # x1(0), chosen
  b: 0.2         # x2(0), chosen
  c: 0.1         # x3(0), chosen
  p: 0.1         # x1_dot(0), chosen
  r: 0.2         # x3_dot(0), chosen
forces:
  - "-k1*x1 - c1*x1_dot + x1**3"
  - "-k2*x2 - c2*x2_dot + x1*x3"
  - "-k3*x3 - c3*x3_dot + x3**3"         # Eq. (184) row 3, corrected (x3_dot)
constraints:
  nonholonomic:
    - "x2_dot - (x3_dot**2 - x1_dot**2)/2"   # Eq. (185)
initial:
  q: {x1: a, x2: b, x3: c}
  q_dot: {x1: p, x3: r}
simulate:
  t_end: 40
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 4001
equilibria:
  bounds: {x1: [-2, 2], x2: [-3, 3], x3: [-3, 3]}   # all nine lines, stable stretch -1 < x2 < 0.5
