# case: max_steps_huge
# expect-field: simulate.max_steps
# expect-line: 19
# expect-message: at most
# commands: all
# guards against: max_steps 10**23 was an internal error writing HDF5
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
  max_steps: 99999999999999999999999
