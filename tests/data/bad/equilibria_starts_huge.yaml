# case: equilibria_starts_huge
# expect-field: equilibria.starts
# expect-line: 18
# expect-message: at most
# commands: all
# guards against: equilibria.starts 10**12 hung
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
  starts: 1000000000000
simulate:
  t_end: 0.5
