# case: inj_in_holonomic
# expect-field: constraints.holonomic[0]
# expect-line: 13
# expect-message: attribute access
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["__import__('os').system('touch @MARKER@')"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
