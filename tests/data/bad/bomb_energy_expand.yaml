# case: bomb_energy_expand
# expect-field: potential
# expect-line: 11
# expect-message: too large|too many terms
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
potential: "(x1 + x2 + 1)**3000"
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
