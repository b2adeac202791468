# case: a 6-term sum to the 60th power (8 million terms expanded)
# expect-field: constraints.nonholonomic[0]
# expect-line: 14
# expect-message: too large|too many terms
# commands: all
# guards against: a 6-term sum to the 60th power hung in expanding
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
  nonholonomic: ["x1_dot - (x1 + x2 + x1_dot + x2_dot + t + k)**60"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
