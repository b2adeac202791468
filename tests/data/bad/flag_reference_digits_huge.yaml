# case: flag_reference_digits_huge
# expect-field: --reference-digits
# expect-line: none
# expect-message: between
# commands: workprecision
# args: --reference-digits 100000
# guards against: --reference-digits 100000 hung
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
