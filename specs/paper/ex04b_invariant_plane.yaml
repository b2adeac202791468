# Udwadia & Bulatovic, Example 4B: Eqs. (81)-(83).
# Free particle (Eq. 55, here in coordinates x1, x2, x3) under the nonholonomic
#   constraint psi = (2*x1 + x3**2)*x1_dot - x2_dot = 0 (Eq. 81).
# Checked: Eq. (5) with this spec reproduces Eq. (82) exactly (scratch sympy).
#   No corrections needed.
# Initial data: Eq. (82), x1(0) = a, x2(0) = b, x3(0) = c, x1_dot(0) = p,
#   x3_dot(0) = r; x2_dot(0) = p*(2*a + c**2) is solved from the constraint.
#   The paper gives no numbers. Chosen: a = 0.5, b = 0, c = 1, p = 1 and r = 0,
#   i.e. a start on the invariant plane x3 = c, x3_dot = 0, where the
#   constraint becomes the holonomic x1**2 + c**2*x1 - x2 = const (monitored as
#   invariant H; it is conserved only on that plane). Set r != 0 to leave it.
cdyn: 1
name: ex04b
description: "Example 4B, Eqs. (81)-(83): free particle with nonholonomic constraint (2*x1 + x3**2)*x1_dot = x2_dot; invariant plane x3 = c on which the constraint is holonomic"
coordinates: [x1, x2, x3]
parameters:
  a: 0.5         # x1(0), chosen
  b: 0           # x2(0), chosen
  c: 1           # x3(0), chosen
  p: 1           # x1_dot(0), chosen
  r: 0           # x3_dot(0): 0 = start on the invariant plane
forces: ["0", "0", "0"]
constraints:
  nonholonomic:
    - "(2*x1 + x3**2)*x1_dot - x2_dot"   # Eq. (81)
invariants:
  E: (x1_dot**2 + x2_dot**2 + x3_dot**2)/2
  H: x1**2 + x3**2*x1 - x2
  I3: x3_dot
initial:
  q: {x1: a, x2: b, x3: c}
  q_dot: {x1: p, x3: r}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
