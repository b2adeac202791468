# case: output_samples_huge
# expect-field: output.samples
# expect-line: 18
# expect-message: at most
# commands: all
# guards against: output.samples 10**12 was a MemoryError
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
output:
  samples: 1000000000000
simulate:
  t_end: 0.5
