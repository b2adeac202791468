# case: bounds_huge
# expect-field: equilibria.bounds.x1
# expect-line: 18
# expect-message: too wide|at most
# commands: all
# guards against: bounds of +-1e308 gave overflow warnings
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
  bounds: {x1: [-1e308, 1e308]}
simulate:
  t_end: 0.5
