# case: coordinates_missing
# expect-field: coordinates
# expect-line: none
# expect-message: is required
# commands: all
# expect-count: any
#
forces: [1]
