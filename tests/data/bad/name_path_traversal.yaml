# case: name_path_traversal
# expect-field: name
# expect-line: 8
# expect-message: file-name-safe
# commands: all
#
cdyn: 1
name: ../../../tmp/pwned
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
