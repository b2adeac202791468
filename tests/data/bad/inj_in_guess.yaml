# case: inj_in_guess
# expect-field: initial.guess.x1
# expect-line: 16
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
  guess: {x1: "__import__('os').system('touch @MARKER@')"}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
