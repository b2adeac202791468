# Case 6a of the stiff/extreme study: the same constraint twice (plus its derivative).
# What it tests: Example 1 (Eqs. 11-18) with the parabola constraint stated twice and,
#   in addition, its time derivative stated as a nonholonomic constraint:
#   rows of A: [1, -x2], [1, -x2], [1, -x2], so rank A = 1 < m = 3 identically.
#   Eq. (5) with the Moore-Penrose inverse must give exactly the motion of Example 1.
# Parameters: Example 1's (k1 = 1, k2 = -1, g = 1, c2 = c4 = 0.5).
# Expected behaviour: every method and formulation matches the non-redundant run (the
#   same settings on specs/paper/ex01_nonautonomous_parabola.yaml with --t-end 20
#   --rtol 1e-10 --atol 1e-12) to within the tolerance (measured <= 1e-8, most 1e-12),
#   with the note "rank A = 1 < m = 3 at the initial state".
cdyn: 1
name: redundant_duplicate
description: "Example 1 with its constraint stated twice and once more as a velocity constraint (rank 1, m = 3)"
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1, c2: 0.5, c4: 0.5}
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1 - x2**2/2 - g*sin(t)"          # Eq. (12)
    - "x1 - x2**2/2 - g*sin(t)"          # the same again
  nonholonomic:
    - "x1_dot - x2*x2_dot - g*cos(t)"    # its time derivative
initial:
  q: {x2: c2}
  q_dot: {x2: c4}
simulate: {t_end: 20, method: DOP853, rtol: 1e-10, atol: 1e-12}
output: {samples: 201}
