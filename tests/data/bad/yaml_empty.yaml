# case: yaml_empty
# expect-field: file
# expect-line: none
# expect-message: spec is empty
# commands: all
#

