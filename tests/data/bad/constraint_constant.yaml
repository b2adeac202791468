# case: constraint_constant
# expect-field: initial
# expect-line: 14
# expect-message: cannot be projected|no consistent
# commands: check,run,workprecision
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2", "1"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
