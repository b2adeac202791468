# Udwadia & Bulatovic, Example 4A: Eqs. (55)-(80), Fig. 3.
# Free particle (Eq. 55) under the Pfaffian nonholonomic constraint
#   psi = x_dot*z - y_dot = 0 (Eq. 56).
# Correction (printed equation of motion only; the spec states Q and psi, which
#   are unaffected): Eq. (57) prints x'' = -x_dot*z_dot/(1 + z**2). Eq. (5)
#   gives x'' = -z*x_dot*z_dot/(1 + z**2) (A = [z, -1, 0], b = -x_dot*z_dot).
#   Evidence: only the corrected form yields the printed closed-form solution
#   Eq. (58), x_dot(t) = p*sqrt(1 + c**2)/sqrt(1 + (r*t + c)**2), and it is
#   consistent with Eq. (79) (right-hand side z*x_dot*z_dot). The y'' and z''
#   rows of Eq. (57) are reproduced exactly.
# Initial data: Eq. (57), x(0) = a, y(0) = b, z(0) = c, x_dot(0) = p,
#   z_dot(0) = r; y_dot(0) = c*p is solved from the constraint. Fig. 3 shows
#   orbits through the origin, so a = b = c = 0; p = r = 1 are chosen.
# Invariants: E (energy, Sec. 4A end), and from Eq. (58) x_dot*sqrt(1 + z**2)
#   (= p*sqrt(1 + c**2)) and z_dot (= r).
cdyn: 1
name: ex04a
description: "Example 4A, Eqs. (55)-(58), Fig. 3: free particle with nonholonomic constraint x_dot*z = y_dot; 2-DOF motion on a twisted surface, trivial orbits for p = 0 or r = 0"
coordinates: [x, y, z]
parameters:
  a: 0           # x(0)  (Fig. 3: orbits through the origin)
  b: 0           # y(0)
  c: 0           # z(0)
  p: 1           # x_dot(0), chosen
  r: 1           # z_dot(0), chosen
forces: ["0", "0", "0"]
constraints:
  nonholonomic:
    - "x_dot*z - y_dot"                  # Eq. (56)
invariants:
  E: (x_dot**2 + y_dot**2 + z_dot**2)/2
  I_x: x_dot*sqrt(1 + z**2)
  I_z: z_dot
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
