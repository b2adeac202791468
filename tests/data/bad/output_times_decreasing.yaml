# case: output_times_decreasing
# expect-field: output.times
# expect-line: 18
# expect-message: strictly increasing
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
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
output:
  times: [0.3, 0.2]
simulate:
  t_end: 0.5
