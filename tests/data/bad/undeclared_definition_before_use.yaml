# case: undeclared_definition_before_use
# expect-field: definitions.a
# expect-line: 12
# expect-message: undeclared name 'b'
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
definitions:
  a: b
  b: x1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
