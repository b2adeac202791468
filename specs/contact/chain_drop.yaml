cdyn: 1
name: chain_drop
description: >-
  a free chain of N point masses joined by rigid links of length L, released at rest on
  a line tilted by a, its lowest mass at height h above a floor y >= 0 that every mass
  may touch (simultaneous and redundant contacts; plastic impacts); --set N=6 for more
parameters: {N: 3, g: 9.81, L: 1, h: 0.5, a: 0.4}
indices: {i: 1..N}
coordinates: ["x[i], y[i]"]
potential: sum(g*y[i] for i in 1..N)
constraints:
  holonomic: ["(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2 for i in 2..N"]
  unilateral: ["y[i]"]
initial:
  q: {"x[i]": "(i - 1)*L*cos(a)", "y[i]": "h + (i - 1)*L*sin(a)"}
  q_dot: {"x[i]": 0, "y[i]": 0}
simulate: {t_end: 3, rtol: 1e-10, atol: 1e-12}
output: {samples: 301}
draw: {points: {"P[i]": ["x[i]", "y[i]"]}}   # cdyn animate: the masses (the links are
# not drawn: a joint template P[i-1]-P[i] would need a P0 the chain does not have)
