# case: flag_rtol_negative
# expect-field: --rtol
# expect-line: none
# expect-message: must be a positive number
# commands: run
# args: --rtol -1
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
