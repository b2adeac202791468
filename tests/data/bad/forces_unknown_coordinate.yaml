# case: forces_unknown_coordinate
# expect-field: forces.x3
# expect-line: 11
# expect-message: unknown coordinate 'x3'
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: {x1: -x1, x3: 1}
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
