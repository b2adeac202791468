# case: bounds_unknown_coordinate
# expect-field: equilibria.bounds.x7
# expect-line: 18
# expect-message: unknown key 'x7'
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
equilibria:
  bounds: {x7: [-1, 1]}
simulate:
  t_end: 0.5
