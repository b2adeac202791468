# Case 3 of the stiff/extreme study: Example 2 near its singular point.
# What it tests: Example 2 (Eqs. 32-39), phi = x1**2 + x1 - x2**2/2 - x2 - g*sin(t), with
#   g = 0.2499, just below the paper's bound |g| < 1/4. In u = x1 + 1/2,
#   v = (x2 + 1)/sqrt(2) the constraint reads v**2 - u**2 = eps(t), eps = 1/4 - g*sin(t),
#   so at t = pi/2 (mod 2 pi) the hyperbola nearly degenerates into the crossing lines
#   through the singular point (-1/2, -1), where A = grad(phi) = [2*x1 + 1, -(x2 + 1)]
#   vanishes. Closest possible approach: sqrt(2*eps_min) = sqrt(2e-4) = 0.01414,
#   where |A| = 0.0141 (vs ~2 elsewhere) and the branch's curvature is ~1/sqrt(eps) = 100.
# Parameters: k1 = k2 = 1 (as ex02), g = 0.2499, x1(0) = c1 = 1.0, x1_dot(0) = c3 = -0.6
#   (chosen by a scan so that the orbit passes through the near-singular vertex at
#   t = 1.57 = pi/2; distance 0.01414 there); x2(0) = -1 + sqrt(1 + 2*c1**2 + 2*c1) = sqrt(5) - 1 = 1.2360680
#   (+ root, selected by the guess), x2_dot(0) from Eq. (39).
# Invariants: gradA = |grad phi| (how close A is to 0), dist = distance to (-1/2, -1).
# Expected behaviour: every method and formulation reaches t_end with residuals
#   <= 2e-7 and agrees with an independent integration of Eq. (35) to <= 5e-7 (at
#   rtol 1e-10; DOP853/Radau ~1e-9..1e-7). The amplification grows as g -> 1/4:
#   with --set g=0.25 (the singular point lies on the constraint at t = pi/2),
#   DOP853 still reaches t_end but its global error grows to ~6e-5 (Radau 1.5e-7),
#   with residuals ~1e-9 (README). Starting AT the singular point is
#   ex02_at_singular.yaml.
cdyn: 1
name: ex02_near_singular
description: "Example 2 with g = 0.2499: the orbit passes 0.014 from the singular point (-1/2, -1) where A -> 0"
coordinates: [x1, x2]
parameters:
  k1: 1
  k2: 1
  g: 0.2499
  c1: 1.0        # x1(0), chosen (passes the near-singular vertex at t = pi/2)
  c3: -0.6       # x1_dot(0), chosen
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1**2 + x1 - x2**2/2 - x2 - g*sin(t)"      # Eq. (32)
invariants:
  gradA: sqrt((2*x1 + 1)**2 + (x2 + 1)**2)
  dist: sqrt((x1 + 1/2)**2 + (x2 + 1)**2)
initial:
  q: {x1: c1}
  q_dot: {x1: c3}
  guess: {x2: 0.6}                                  # + root of Eq. (38)
simulate:
  t_end: 20
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
output:
  every: 0.001
