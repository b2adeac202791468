# case: yaml_merge_key
# expect-field: spec
# expect-line: 17
# expect-message: keys must be plain names
# commands: all
#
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
<<: {k: 1}
simulate:
  t_end: 0.5
