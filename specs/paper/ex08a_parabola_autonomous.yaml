# Udwadia & Bulatovic, Example 8A: Eqs. (126)-(129), Fig. 4.
# Example 1 with g = 0: the system (11) on the fixed parabola x1 = x2**2/2
#   (Eq. 126). Equilibria: the origin and, for k1*k2 < 0, the two points
#   x2 = +-sqrt(-2*k2/k1), x1 = -k2/k1.
# Parameters: Fig. 4(b), k1 = 1, k2 = -1 (unstable unconstrained system;
#   origin conditionally unstable, the two points x2 = +-sqrt(2), x1 = 1
#   conditionally stable). Fig. 4(a) uses k1 = -1, k2 = 1.
# Initial data: the paper gives none; chosen c2 = x2(0) = 1, c4 = x2_dot(0) = 0,
#   a periodic orbit around x2 = sqrt(2) (reduced energy -0.375 < 0, inside the
#   separatrix); x1(0) = c2**2/2, x1_dot(0) = c2*c4 are solved.
# Checked: on the constraint, the x2 row of Eq. (5) equals the reduced equation
#   (127) (scratch sympy). The potential gives the conserved energy (Eq. 128).
# Correction noted (not used by the spec): the third row of Eq. (129) prints
#   x2_dot**3 where Eq. (5) gives x2*x2_dot**2, i.e.
#   -(k2*x2 + x2*x2_dot**2 + k1*x1*x2)/(1 + x2**2).
cdyn: 1
name: ex08a
description: "Example 8A, Eqs. (126)-(129), Fig. 4(b): 2-DOF system on the parabola x1 = x2**2/2; holonomic constraint creates two extra isolated equilibria and changes stability"
coordinates: [x1, x2]
parameters:
  k1: 1          # Fig. 4(b)
  k2: -1         # Fig. 4(b)
  c2: 1          # x2(0), chosen
  c4: 0          # x2_dot(0), chosen
potential: "(k1*x1**2 + k2*x2**2)/2"      # Eq. (29): Q = -[k1*x1, k2*x2]
constraints:
  holonomic:
    - "x1 - x2**2/2"                     # Eq. (126)
initial:
  q: {x2: c2}
  q_dot: {x2: c4}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
equilibria:
  bounds: {x1: [-1, 4], x2: [-3, 3]}     # contains (0, 0) and (1, +-sqrt(2))
