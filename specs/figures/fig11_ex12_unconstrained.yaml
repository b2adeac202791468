# Figure 11 of Udwadia & Bulatovic: the unconstrained system (184) of Example 12,
# i.e. specs/paper/ex12 without the constraint (185), with the same parameters (chosen
# there: k = (1, 1, 4), c = (0.5, 0.3, 1)) and the corrected third row (-c3*x3_dot, C11).
# Its equilibria are the nine isolated points x1 in {0, +-sqrt(k1)}, x3 in {0, +-sqrt(k3)},
# x2 = x1*x3/k2 (Eq. 186); by Eq. (187) only the origin is stable. Fig. 11 shows them
# with the nine lines of constrained equilibria that sprout from them
# (`cdyn equilibria specs/paper/ex12_nine_lines.yaml`).
cdyn: 1
name: fig11_ex12_unconstrained
description: "Example 12, Eq. (184) without the constraint: nine isolated equilibria (Fig. 11)"
coordinates: [x1, x2, x3]
parameters:
  k1: 1
  k2: 1
  k3: 4
  c1: 0.5
  c2: 0.3
  c3: 1
forces:
  - "-k1*x1 - c1*x1_dot + x1**3"
  - "-k2*x2 - c2*x2_dot + x1*x3"
  - "-k3*x3 - c3*x3_dot + x3**3"         # Eq. (184) row 3, corrected (x3_dot)
equilibria:
  bounds: {x1: [-2, 2], x2: [-3, 3], x3: [-3, 3]}
