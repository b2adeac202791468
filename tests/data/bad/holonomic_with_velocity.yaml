# case: holonomic_with_velocity
# expect-field: constraints.holonomic[0]
# expect-line: 13
# expect-message: may not contain velocities
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2 + x1_dot"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
