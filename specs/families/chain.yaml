cdyn: 1
name: chain
description: >-
  planar chain of N point masses under gravity, hanging from a pivot at the origin
  (Cartesian coordinates, n = 2N, N length constraints); --set N=200 for 200 links
parameters: {N: 3, g: 9.81, L: 1}
indices: {i: 1..N}
coordinates: ["x[i], y[i]"]
boundary: {"x[0]": 0, "y[0]": 0}        # the pivot
forces: {"y[i]": -g}
constraints:
  holonomic: ["(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2"]
initial:                                 # at rest on a line 30 degrees below the horizontal
  q: {"x[i]": "i*L*cos(pi/6)", "y[i]": "-i*L*sin(pi/6)"}
  q_dot: {"x[i]": 0, "y[i]": 0}
simulate: {t_end: 1, method: DOP853, rtol: 1e-8, atol: 1e-10}
output: {samples: 101}
