"""Index and boundary names that would silently change the model are refused.

Before, ``sum(... for y in 1..3)`` beside a coordinate ``y`` replaced the coordinate by
1, 2, 3 inside the sum (only a parameter's name was refused), an entry's own ``for y in
1..2`` did the same, an index ``y`` under `indices` was blamed on an entry that used
the coordinate (``forces.y: a key is one family member ...``), and a coordinate ``x0``
beside ``boundary: {"x[0]": 0}`` silently took the boundary value in every reference to
``x[0]``. Each is now refused at its own field.
"""

from __future__ import annotations

import pytest

from tests.spec.helpers import errors, only

HEAD = """\
    parameters: {N: 3}
    indices: {i: 1..N}
    coordinates: ["x[i]", y]
    definitions: {d: 2*y}
"""


@pytest.mark.parametrize(("index", "kind"), [("y", "coordinate"), ("d", "definition"),
                                             ("N", "parameter"), ("x", "coordinate family"),
                                             ("x2", "coordinate")])
def test_sum_index_named_like_a_declared_name_is_refused(index: str, kind: str):
    lines = errors(HEAD + f"""\
    forces: {{y: "d + sum(x[i]*{index} for {index} in 1..3 for i in 1..N)"}}
    """)
    only(lines, 5, "forces.y", rf"^the sum's index '{index}' is a {kind}'s name")


def test_entry_clause_named_like_a_coordinate_is_refused():
    only(errors(HEAD + """\
    constraints: {holonomic: ["x[i] - y - d for y in 1..2"]}
    """), 5, "constraints.holonomic[0]", r"^the index 'y' is a coordinate's name")


def test_declared_index_named_like_a_coordinate_is_blamed_on_indices():
    only(errors("""\
    parameters: {N: 3}
    indices: {i: 1..N, y: 1..2}
    coordinates: ["x[i]", y]
    forces: {y: "-y"}
    """), 2, "indices.y", r"^'y' is a coordinate's name$")


def test_boundary_value_named_like_a_coordinate_is_refused():
    only(errors("""\
    parameters: {N: 3}
    indices: {i: 1..N}
    coordinates: ["x[i]", x0]
    boundary: {"x[0]": 0}
    constraints: {holonomic: ["x[i] - x[i-1] - 1", "x0"]}
    """), 4, "boundary.x[0]", r"^'x0' is a coordinate, and x\[0\] would be another value")


def test_boundary_pattern_reaching_a_parameter_name_is_refused():
    """A pattern key (``z[0, j]``) is checked where a reference reaches it."""
    lines = errors("""\
    parameters: {N: 2, z0_1: 5}
    indices: {i: 1..N, j: 1..N}
    coordinates: ["z[i, j]"]
    boundary: {"z[0, j]": "j"}
    constraints: {holonomic: ["z[i, j] - z[i-1, j] - z0_1"]}
    """)
    only(lines, 5, "constraints.holonomic[i=1, j=1]",
         r"^z\[0, 1\] would take the value of boundary.z\[0, j\], but 'z0_1' is a parameter")
