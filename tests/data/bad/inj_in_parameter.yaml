# case: inj_in_parameter
# expect-field: parameters.k
# expect-line: 10
# expect-message: attribute access
# commands: all
# guards against: a bad parameter value gave false undeclared-name lines
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: "__import__('os').system('touch @MARKER@')"
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
