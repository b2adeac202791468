# case: mass_empty_no_coordinates
# expect-field: coordinates
# expect-line: 8
# expect-message: at least one coordinate
# commands: all
# guards against: mass: [] with no coordinates was "internal error: ValueError: zero-size array", found by the slow loader fuzz
cdyn: 1
coordinates: []
mass: []
