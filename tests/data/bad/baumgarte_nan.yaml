# case: baumgarte_nan
# expect-field: simulate.baumgarte.alpha
# expect-line: 19
# expect-message: must be finite
# commands: all
# guards against: .nan said "must be a number"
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
  baumgarte: {alpha: .nan}
