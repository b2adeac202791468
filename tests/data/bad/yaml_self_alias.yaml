# case: yaml_self_alias
# expect-field: yaml
# expect-line: 18
# expect-message: anchors \(&name\) are not allowed
# commands: all
# expect-count: any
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
loop: &l [*l]
simulate:
  t_end: 0.5
