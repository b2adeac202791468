# case: flag_components_unknown
# expect-field: --components
# expect-line: none
# expect-message: q, q_dot or all
# commands: workprecision
# args: --components zz
# guards against: --components zz was an internal error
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
simulate:
  t_end: 0.5
