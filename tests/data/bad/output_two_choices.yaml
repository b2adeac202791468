# case: output_two_choices
# expect-field: output
# expect-line: 18
# expect-message: only one of
# commands: all
#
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
  samples: 10
  every: 0.1
simulate:
  t_end: 0.5
