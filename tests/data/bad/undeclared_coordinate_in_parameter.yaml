# case: undeclared_coordinate_in_parameter
# expect-field: parameters.k
# expect-line: 10
# expect-message: undeclared name 'x1'
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: x1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
