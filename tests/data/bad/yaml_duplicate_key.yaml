# case: yaml_duplicate_key
# expect-field: forces
# expect-line: 17
# expect-message: duplicate key 'forces'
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
forces: ["x1", "x2"]
simulate:
  t_end: 0.5
