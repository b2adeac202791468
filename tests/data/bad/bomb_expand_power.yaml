# case: (x1+x2)**10000: expanding its derivatives would never finish
# expect-field: constraints.holonomic[0]
# expect-line: 13
# expect-message: too large|too many terms
# commands: all
# guards against: (x1+x2)**10000 in a constraint hung in expanding
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - (x1 + x2)**10000"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
