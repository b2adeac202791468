# case: workprecision_components
# expect-field: workprecision.components
# expect-line: 18
# expect-message: must be q, q_dot or all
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
  components: xyz
simulate:
  t_end: 0.5
