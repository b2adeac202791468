# case: set_unknown_name
# expect-field: --set nosuch
# expect-line: none
# expect-message: no parameter named 'nosuch'
# commands: all
# args: --set nosuch=1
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
