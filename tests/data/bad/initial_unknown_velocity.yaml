# case: initial_unknown_velocity
# expect-field: initial.q_dot.x9
# expect-line: 16
# expect-message: unknown velocity 'x9'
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
  q_dot: {x2: 0.1, x9: 1}
simulate:
  t_end: 0.5
