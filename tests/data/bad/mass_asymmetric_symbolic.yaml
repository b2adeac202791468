# case: mass_asymmetric_symbolic
# expect-field: mass
# expect-line: 11
# expect-message: not symmetric
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
mass: [[1, x1], [x2, 1]]
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
