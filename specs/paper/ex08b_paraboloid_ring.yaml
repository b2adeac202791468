# Udwadia & Bulatovic, Example 8B: Eqs. (130)-(147), Figs. 5-9; this spec
#   reproduces the computation of Fig. 6 (stable ring case).
# The 3-DOF system (130) on the paraboloid x1 = (x2**2 + x3**2)/2 (Eq. 131).
#   For k2 = k3 = k, k*k1 < 0 the equilibria are the origin and the ring
#   x2**2 + x3**2 = rho**2, rho = sqrt(-2*k/k1), x1 = rho**2/2 (case 7).
# Parameters (Fig. 6): k1 = 2, k2 = k3 = k = -4, so rho = 2 (the caption's
#   "rho = 2 theta0 = pi/3" reads rho = 2, theta0 = pi/6, as in the text).
#   Origin unstable, ring stable with respect to x, x_dot, theta_dot.
# Initial data (text before Fig. 5): q2 = x2 = (rho + eps1)*cos(theta0),
#   q3 = x3 = (rho + eps1)*sin(theta0), x2_dot = eps2, x3_dot = eps3 with
#   theta0 = pi/6, eps1 = 0.2, eps2 = eps3 = 0 (Fig. 6; Fig. 7 uses
#   eps2 = 0.02). x1(0) and x1_dot(0) are solved from the constraint.
#   Horizon 16 s as in the paper.
# Checked: Eq. (5) with this spec reproduces Eq. (132) exactly (scratch sympy).
# Correction noted (not used by the spec): in Eq. (133) Delta must read
#   1 + q2**2 + q3**2 (printed 1 + q2_dot**2 + q3_dot**2) and the printed
#   f1, f2 are garbled; for k2 = k3 = k Eq. (5) gives
#   f1 = -q2*[k + k1*(q2**2 + q3**2)/2 + q2_dot**2 + q3_dot**2], f2 likewise
#   with q3 (the printed case-(7) f1 omits q2_dot**2).
# Invariants: energy (from the potential, Eq. 134) and, since k2 = k3, the
#   angular momentum q2*q3_dot - q3*q2_dot (Eq. 138).
cdyn: 1
name: ex08b
description: "Example 8B, Eqs. (130)-(147), Fig. 6: 3-DOF system on the paraboloid x1 = (x2**2 + x3**2)/2; ring of nonisolated stable equilibria of radius rho = 2 around an unstable origin"
coordinates: [x1, x2, x3]
parameters:
  k1: 2          # Fig. 6
  k2: -4         # Fig. 6, k2 = k3 = k
  k3: -4         # Fig. 6
  rho: sqrt(-2*k2/k1)   # ring radius, = 2
  theta0: pi/6   # Fig. 6
  eps1: 0.2      # Fig. 6
  eps2: 0        # Fig. 6 (Fig. 7: 0.02)
  eps3: 0        # Fig. 6
potential: "(k1*x1**2 + k2*x2**2 + k3*x3**2)/2"   # Eq. (130): Q = -[k1*x1, k2*x2, k3*x3]
constraints:
  holonomic:
    - "x1 - (x2**2 + x3**2)/2"           # Eq. (131)
invariants:
  L_ang: x2*x3_dot - x3*x2_dot           # Eq. (138), conserved for k2 = k3
initial:
  q: {x2: (rho + eps1)*cos(theta0), x3: (rho + eps1)*sin(theta0)}
  q_dot: {x2: eps2, x3: eps3}
simulate:
  t_end: 16
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 1601
equilibria:
  bounds: {x1: [-1, 5], x2: [-3, 3], x3: [-3, 3]}   # origin and the ring rho = 2 (x1 = 2)
