# case: inconsistent_initial_check
# expect-field: initial
# expect-line: 14
# expect-message: violates constraints.holonomic\[0\].*consistency: check
# commands: check,run,workprecision
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x1: 1, x2: 0.5}
  consistency: check
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
