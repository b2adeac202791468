# Case 8 of the stiff/extreme study: Example 1 over the paper's horizon, drift growth.
# What it tests: Example 1 (Eqs. 11-18) at the paper's settings (t in [0, 2000],
#   DOP853, rtol 2.5e-13, atol 1e-14; Figs. 1-2). The standard formulation integrates the
#   "shadow" equation phi'' = 0 (Lyapunov-unstable: roundoff and truncation errors in phi
#   do a random walk with drift), constraint-velocity (Eq. 129) does not integrate
#   x1_dot. The growth of |phi| and |phi_dot| with t is fitted on log-log axes from the
#   HDF5 samples (envelope maxima on 40 log-spaced windows of [10, 2000]).
# Parameters: the paper's (k1 = 1, k2 = -1, g = 1, c2 = c4 = 0.5). The invariant E is
#   the energy-like quantity (x_dot**2 + k1*x1**2 + k2*x2**2)/2; it is not conserved
#   (moving constraint), so its drift is measured against an independent integration of
#   the reduced Eq. (24).
# Expected behaviour (measured, README table): standard |phi| grows ~ t^1.3..1.8 to
#   5e-10 (Python backend) .. 4e-9 (compiled backend) at t = 2000, constraint-velocity
#   ~ t^0.75 to 5e-12 with phi_dot at machine precision; global error in x2 and E
#   grows ~ t^2 (phase error) to ~2e-8 for constraint-velocity and 5e-7..3e-6 standard.
#   The standard-formulation drift is roundoff-dominated: it varies ~8x between
#   rtol 2.4e-13, 2.5e-13 and 2.6e-13 (finding F8).
cdyn: 1
name: long_horizon_ex01
description: "Example 1 at the paper's settings to t = 2000 with an energy-like monitor"
coordinates: [x1, x2]
parameters:
  k1: 1
  k2: -1
  g: 1
  c2: 0.5
  c4: 0.5
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1 - x2**2/2 - g*sin(t)"          # Eq. (12)
invariants:
  E: (x1_dot**2 + x2_dot**2 + k1*x1**2 + k2*x2**2)/2
initial:
  q: {x2: c2}
  q_dot: {x2: c4}
simulate:
  t_start: 0
  t_end: 2000
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  every: 0.05
