# case: yaml_unknown_top_key
# expect-field: simulat
# expect-line: 17
# expect-message: did you mean 'simulate'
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
simulat: {}
simulate:
  t_end: 0.5
