# case: name_inj_force_key
# expect-field: forces.__import__('os').system('touch @MARKER@')
# expect-line: 11
# expect-message: unknown coordinate
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: {"__import__('os').system('touch @MARKER@')": x1}
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
