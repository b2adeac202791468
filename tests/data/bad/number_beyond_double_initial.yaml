# case: number_beyond_double_initial
# expect-field: initial.q.x2
# expect-line: 15
# expect-message: too large
# commands: all
# guards against: -1e400 in initial.q was inf at run time
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: -1e400}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
