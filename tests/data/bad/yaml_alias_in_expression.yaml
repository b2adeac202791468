# case: yaml_alias_in_expression
# expect-field: yaml
# expect-line: 12
# expect-message: anchors|aliases
# commands: all
# expect-count: any
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: [&f "-k*x1", *f]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
simulate:
  t_end: 0.5
