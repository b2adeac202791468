# case: workprecision_tolerances_junk
# expect-field: workprecision.tolerances
# expect-line: 18
# expect-message: cannot read|must be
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
workprecision:
  tolerances: abc
simulate:
  t_end: 0.5
