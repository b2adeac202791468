"""Every independent problem of a family spec is reported at once.

Before, a refused `boundary` entry stopped the spec there: a bad `units` key (or any later
problem) appeared only once the boundary entry was fixed, against "every problem is
reported at once". Now a refused boundary entry is left out (the references it would have
given are not reported again), and when `indices` or a family declaration is refused, the
sections that name no coordinate or parameter (`simulate`, `output`, `name`, ...) are
still checked.
"""

from __future__ import annotations

from tests.spec.helpers import errors, find


def test_bad_boundary_key_and_bad_units_key_are_reported_together():
    lines = errors("""\
    parameters: {N: 3}
    indices: {i: 1..N}
    coordinates: ["x[i]"]
    boundary: {"x[0, 1]": 0}
    constraints: {holonomic: ["x[i] - x[i-1] - 1"]}
    units: {t: s, xx: m}
    """)
    assert len(lines) == 2, lines
    find(lines, 4, "boundary.x[0, 1]", r"^x has 1 subscript")
    find(lines, 6, "units.xx", r"^unknown key 'xx'")


def test_refused_boundary_value_and_a_later_section_are_reported_together():
    """The constraint that reaches the refused x[0] is not blamed a second time."""
    lines = errors("""\
    parameters: {N: 3}
    indices: {i: 1..N}
    coordinates: ["x[i]"]
    boundary: {"x[0]": "LL"}
    constraints: {holonomic: ["x[i] - x[i-1] - 1"]}
    simulate: {t_end: -1}
    """)
    assert len(lines) == 2, lines
    find(lines, 4, "boundary.x[0]", r"^undeclared name 'LL'")
    find(lines, 6, "simulate.t_end", r"must be greater than t_start")


def test_refused_index_still_checks_the_sections_that_name_nothing():
    lines = errors("""\
    parameters: {N: 3}
    indices: {i: 1..M}
    coordinates: ["x[i]"]
    simulate: {t_end: -1, method: RK99}
    output: {samples: 0}
    units: {t: s, xx: m}
    """)
    find(lines, 2, "indices.i", r"unknown index 'M'")
    find(lines, 4, "simulate.method", r"^unknown method 'RK99'")
    find(lines, 4, "simulate.t_end", r"must be greater than t_start")
    find(lines, 5, "output.samples", r".")
    # units names coordinates: it waits for the families.
    assert not any("units" in line for line in lines), lines
