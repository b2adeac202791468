# case: flag_t_end_inf
# expect-field: --t-end
# expect-line: none
# expect-message: finite
# commands: run,workprecision
# args: --t-end inf
# guards against: --t-end inf ran 15 s, then exit 3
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
