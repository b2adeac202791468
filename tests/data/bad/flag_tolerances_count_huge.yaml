# case: flag_tolerances_count_huge
# expect-field: --tolerances
# expect-line: none
# expect-message: at most
# commands: workprecision
# args: --tolerances 1e-4:1e-6:1000000000
# guards against: --tolerances 1e-4:1e-6:1000000000 hung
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
