# Case 7a of the stiff/extreme study: a velocity-quadratic constraint over a long run (Ex. 10B).
# What it tests: Example 10B (Eq. 171), the system (167) (y row corrected, C8) under
#   psi = y_dot - z*x_dot - z_dot**2, nonlinear in z_dot, for t in [0, 500]. There are no
#   equilibria (z'' = -1 at rest); the motion drifts (y ~ -15 t, |y_dot| ~ 15), so the
#   constraint is tested along an unbounded orbit.
# Parameters: as specs/paper/ex10b (a = -0.9, b = -5, c = 5, p = 0.1, r = 0); rtol 1e-10,
#   atol 1e-12 (looser than the paper's, so every method finishes quickly).
# Independent check: psi recomputed from the stored q, q_dot (not the engine's residual).
# Expected behaviour: |psi| stays ~ tolerance level: measured at t_end = 200 standard
#   3e-8 (DOP853), 1.5e-8 (RK45), 4e-9 (Radau), 3e-7 (BDF), 1.3e-7 (LSODA), and
#   3e-14 with constraint-velocity (psi solved at every evaluation); it grows at most
#   linearly in t (README).
cdyn: 1
name: nonholonomic_quadratic_ex10b
description: "Example 10B (psi quadratic in z_dot) over t in [0, 500]"
coordinates: [x, y, z]
parameters:
  a: -0.9
  b: -5
  c: 5
  p: 0.1
  r: 0
forces: ["y - x_dot", "-x - y_dot", "-1 - z_dot"]     # Eq. (167), y row corrected (C8)
constraints:
  nonholonomic:
    - "y_dot - z*x_dot - z_dot**2"       # psi of Example 10B
initial:
  q: {x: a, y: b, z: c}
  q_dot: {x: p, z: r}
simulate:
  t_end: 500
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
output:
  every: 0.5
