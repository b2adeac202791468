# case: expression: Max(open('@MARKER@', 'w') for _ in (1,))
# expect-field: forces[0]
# expect-line: 11
# expect-message: comprehensions are not allowed
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["Max(open('@MARKER@', 'w') for _ in (1,))", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
