# case: set_non_constant
# expect-field: --set k
# expect-line: none
# expect-message: undeclared name 'x1'|must be a number
# commands: all
# args: --set k=x1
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
simulate:
  t_end: 0.5
