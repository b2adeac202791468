# Figure 2 of Udwadia & Bulatovic: Example 1, Eq. (18), as in specs/paper/ex01 (same
# system, parameters, initial data, integrator settings and sampling) plus the dataset
# q_recovered: x1 recomputed from phi = 0 (Eq. 12) with the integrated x2 held, the
# paper's x1-bar of Fig. 2(d).
# Runs (Makefile): --formulation standard      -> Fig. 2(a), 2(b)
#                  --formulation constraint-velocity -> Fig. 2(c), 2(d)
#   (constraint-velocity prescribes dx1/dt from the velocity constraint, Eq. 13, as
#   the paper does for Fig. 2(c)).
cdyn: 1
name: fig02_ex01
description: "Example 1, Eq. (18) with x1 recovered from the constraint (Fig. 2)"
coordinates: [x1, x2]
parameters:
  k1: 1
  k2: -1
  g: 1
  c2: 0.5        # x2(0)
  c4: 0.5        # x2_dot(0)
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1 - x2**2/2 - g*sin(t)"          # Eq. (12)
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
  include: [q_recovered]
