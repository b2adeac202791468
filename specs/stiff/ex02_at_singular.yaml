# Case 3b of the stiff/extreme study: Example 2 started AT its singular point.
# What it tests: with g = 1/4 and t_start = pi/2 the constraint
#   phi = x1**2 + x1 - x2**2/2 - x2 - g*sin(t) passes through (-1/2, -1), where
#   A = grad(phi) = 0 (rank 0 < m = 1) and phi_t = -g*cos(t) = 0, so phi_dot = 0 holds
#   for every velocity; the second-order condition phi_ddot = 2*x1_dot**2 - x2_dot**2
#   + g*sin(t) = 0.18 - 0.01 + 0.25 != 0 cannot be met by any acceleration (A q'' = 0).
#   No motion with finite constraint forces starts here.
# Parameters: k1 = k2 = 1, g = 0.25, t_start = pi/2, q = (-0.5, -1), q_dot = (0.3, 0.1).
# Expected behaviour: the run must fail (exit 3) and say what went singular: A (the
#   gradient of constraints.holonomic[0]) has rank 0 at t = pi/2. It does (since issue #5's
#   fix, README finding F3): "A has rank 0 < m = 1 at the initial state ... and
#   A q_ddot = b has no solution there (inconsistency 0.42): A = 0: every constraint
#   gradient vanishes; a singular configuration". (Before: "Required step size is less
#   than spacing between numbers" with a note calling it "redundant constraints".)
cdyn: 1
name: ex02_at_singular
description: "Example 2 with g = 1/4 started at the singular point (-1/2, -1) at t = pi/2 (A = 0)"
coordinates: [x1, x2]
parameters:
  k1: 1
  k2: 1
  g: 0.25
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1**2 + x1 - x2**2/2 - x2 - g*sin(t)"
initial:
  q: {x1: -0.5, x2: -1}
  q_dot: {x1: 0.3, x2: 0.1}
  consistency: check
simulate:
  t_start: 1.5707963267948966
  t_end: 3
  rtol: 1e-10
  atol: 1e-12
output:
  samples: 11
