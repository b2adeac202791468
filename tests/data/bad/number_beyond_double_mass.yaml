# case: number_beyond_double_mass
# expect-field: mass[0]
# expect-line: 11
# expect-message: too large
# commands: all
# guards against: 10**1000 in the mass was an internal error
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
mass: ["10**1000", 1]
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
