# case: flag_repeat_zero
# expect-field: --repeat
# expect-line: none
# expect-message: at least 1
# commands: workprecision
# args: --repeat 0
# guards against: --repeat 0 was a wrong success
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
