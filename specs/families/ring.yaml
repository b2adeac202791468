cdyn: 1
name: ring
description: >-
  N beads on a circle of radius R, each joined to its two neighbours by a spring of
  stiffness k and rest length 0 (the index is periodic: bead N+1 is bead 1); the beads
  start evenly spaced, turning at rate w with a wave of amplitude a in their rates
parameters:
  N: 3
  k: 1
  R: 1
  w: 0.5
  a: 0.1
  theta[i]: 2*pi*i/N                   # initial angle of bead i: evenly spaced ...
  rate[i]: w + a*sin(theta[i])         # ... turning at rates with a wave in them
indices: {i: {range: 1..N, periodic: true}}
coordinates: ["x[i], y[i]"]
definitions:
  r2[i]: x[i]**2 + y[i]**2
forces:
  "x[i]": k*(x[i+1] - 2*x[i] + x[i-1])
  "y[i]": k*(y[i+1] - 2*y[i] + y[i-1])
constraints:
  holonomic: ["r2[i] - R**2"]
invariants:                                       # conserved: internal and radial forces
  angular_momentum: sum(x[i]*y_dot[i] - y[i]*x_dot[i] for i in 1..N)
initial:
  q: {"x[i]": "R*cos(theta[i])", "y[i]": "R*sin(theta[i])"}
  q_dot: {"x[i]": "-rate[i]*R*sin(theta[i])", "y[i]": "rate[i]*R*cos(theta[i])"}
simulate: {t_end: 10, method: DOP853, rtol: 1e-10, atol: 1e-12}
output: {samples: 201}
