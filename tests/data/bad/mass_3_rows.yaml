# case: mass_3_rows
# expect-field: mass
# expect-line: 11
# expect-message: must be 2x2
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
mass: [[1, 0], [0, 1], [0, 0]]
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
