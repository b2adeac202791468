# case: yaml_python_root_tag
# expect-field: yaml
# expect-line: 7
# expect-message: tags are not allowed
# commands: all
#
--- !!python/object/apply:os.system
args: ["touch @MARKER@"]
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
