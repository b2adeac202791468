# case: mass [x2, 1] at x2 = -0.5
# expect-field: mass
# expect-line: 11
# expect-message: not positive definite at the initial state
# commands: check,run,workprecision
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
mass: [x2, 1]
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: -0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
