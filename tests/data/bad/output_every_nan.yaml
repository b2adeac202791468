# case: output_every_nan
# expect-field: output.every
# expect-line: 18
# expect-message: must be finite
# commands: all
# guards against: .nan said "must be a number"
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
  every: .nan
simulate:
  t_end: 0.5
