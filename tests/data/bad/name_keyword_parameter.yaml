# case: name_keyword_parameter
# expect-field: parameters.lambda
# expect-line: 11
# expect-message: Python keyword
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
  lambda: 2
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
