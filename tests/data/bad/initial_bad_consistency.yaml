# case: initial_bad_consistency
# expect-field: initial.consistency
# expect-line: 16
# expect-message: must be 'project' or 'check'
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
  consistency: always
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
