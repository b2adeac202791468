# Case 7b of the stiff/extreme study: a velocity-quadratic constraint over a long run (Ex. 12).
# What it tests: Example 12 (Eqs. 184-189, C11 applied), psi = x2_dot - (x3_dot**2 -
#   x1_dot**2)/2, nonlinear in two velocities, with damping, for t in [0, 200]: the
#   orbit decays onto the equilibrium line x1 = x3 = 0 (stable stretch -1 < x2 < 0.5),
#   so psi is tested both in motion and at rest (where A = [x1_dot, 1, -x3_dot] -> [0, 1, 0]).
# Parameters: as specs/paper/ex12 (k = 1, 1, 4; c = 0.5, 0.3, 1), with a more energetic
#   start (x1_dot(0) = 0.5, x3_dot(0) = 1, chosen; x2_dot(0) = (1 - 0.25)/2 = 0.375 solved).
# Independent check: psi recomputed from the stored q, q_dot.
# Expected behaviour: |psi| <= ~1e-10 for every method (standard) and ~1e-15 with
#   constraint-velocity; x2 settles inside the stable stretch.
cdyn: 1
name: nonholonomic_quadratic_ex12
description: "Example 12 (psi quadratic in x1_dot, x3_dot) over t in [0, 200]"
coordinates: [x1, x2, x3]
parameters:
  k1: 1
  k2: 1
  k3: 4
  c1: 0.5
  c2: 0.3
  c3: 1
  a: 0.1         # x1(0)
  b: 0.2         # x2(0)
  c: 0.1         # x3(0)
  p: 0.5         # x1_dot(0), chosen
  r: 1           # x3_dot(0), chosen
forces:
  - "-k1*x1 - c1*x1_dot + x1**3"
  - "-k2*x2 - c2*x2_dot + x1*x3"
  - "-k3*x3 - c3*x3_dot + x3**3"         # Eq. (184) row 3, corrected (C11)
constraints:
  nonholonomic:
    - "x2_dot - (x3_dot**2 - x1_dot**2)/2"   # Eq. (185)
initial:
  q: {x1: a, x2: b, x3: c}
  q_dot: {x1: p, x3: r}
simulate:
  t_end: 200
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
output:
  every: 0.1
