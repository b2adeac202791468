# case: initial_q_list
# expect-field: initial.q
# expect-line: 15
# expect-message: must be a mapping
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: [0.1, 0.5, 1]
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
