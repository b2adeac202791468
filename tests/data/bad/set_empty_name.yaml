# case: set_empty_name
# expect-field: --set
# expect-line: none
# expect-message: expected NAME=VALUE
# commands: all
# args: --set =1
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
