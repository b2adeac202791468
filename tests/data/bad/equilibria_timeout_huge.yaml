# case: equilibria_timeout_huge
# expect-field: equilibria.symbolic_timeout
# expect-line: 18
# expect-message: at most
# commands: all
# guards against: symbolic_timeout 1e300 was an internal error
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
equilibria:
  symbolic_timeout: 1e300
simulate:
  t_end: 0.5
