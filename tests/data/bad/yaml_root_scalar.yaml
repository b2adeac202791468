# case: yaml_root_scalar
# expect-field: spec
# expect-line: 7
# expect-message: must be a mapping of sections
# commands: all
#
hello
