# case: inj_in_invariant
# expect-field: invariants.H
# expect-line: 18
# expect-message: attribute access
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
invariants:
  H: "__import__('os').system('touch @MARKER@')"
simulate:
  t_end: 0.5
