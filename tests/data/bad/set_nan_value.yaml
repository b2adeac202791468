# case: set_nan_value
# (was "undeclared name 'nan'": a --set value must be a finite number, and says so)
# expect-field: --set k
# expect-line: none
# expect-message: must be finite, got 'nan'
# commands: all
# args: --set k=nan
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
simulate:
  t_end: 0.5
