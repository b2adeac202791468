# case: name_bool_coordinate
# expect-field: coordinates[2]
# expect-line: 8
# expect-message: must be a name.*boolean
# commands: all
#
cdyn: 1
coordinates: [x1, x2, yes]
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
