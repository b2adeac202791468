# case: number_beyond_double
# expect-field: parameters.k
# expect-line: 10
# expect-message: too large
# commands: all
# guards against: 1e400 in a parameter was inf at run time
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1e400
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
