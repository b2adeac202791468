# case: output_every_tiny
# expect-field: output.every
# expect-line: 18
# expect-message: too many samples|at most
# commands: all
# guards against: output.every 1e-300 was a ValueError
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
output:
  every: 1e-300
simulate:
  t_end: 0.5
