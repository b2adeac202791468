# case: yaml_root_list
# expect-field: spec
# expect-line: 7
# expect-message: must be a mapping of sections
# commands: all
#
- x1
- x2
