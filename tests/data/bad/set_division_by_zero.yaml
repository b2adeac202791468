# case: set_division_by_zero
# expect-field: --set k
# expect-line: none
# expect-message: undefined or infinite
# commands: all
# args: --set k=1/0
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
