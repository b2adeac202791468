# case: name_inj_invariant
# expect-field: invariants.__import__('os').system('touch @MARKER@')
# expect-line: 18
# expect-message: not a valid name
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
  "__import__('os').system('touch @MARKER@')": x1
simulate:
  t_end: 0.5
