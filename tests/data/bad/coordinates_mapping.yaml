# case: coordinates_mapping
# expect-field: coordinates
# expect-line: 9
# expect-message: must be a list of names
# commands: all
# expect-count: any
#
cdyn: 1
coordinates: {x1: 1}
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
