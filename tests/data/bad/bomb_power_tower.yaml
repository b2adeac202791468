# case: expression: ((2**999)**999)**999
# expect-field: forces[0]
# expect-line: 11
# expect-message: too large
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["((2**999)**999)**999", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
