# case: yaml_duplicate_nested_key
# expect-field: initial.q.x2
# expect-line: 15
# expect-message: duplicate key 'x2'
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
  q: {x2: 0.5, x2: 0.7}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
