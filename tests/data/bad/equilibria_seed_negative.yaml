# case: equilibria_seed_negative
# expect-field: equilibria.seed
# expect-line: 18
# expect-message: >= 0|non-negative
# commands: all
# guards against: equilibria.seed -1 was an internal error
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
equilibria:
  seed: -1
simulate:
  t_end: 0.5
