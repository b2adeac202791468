# case: 1e999999999 read as an exact number (10**999999999)
# expect-field: parameters.k
# expect-line: 10
# expect-message: too large
# commands: all
# guards against: 1e999999999 hung: sympy built 10**999999999
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1e999999999
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
