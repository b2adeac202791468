"""Bad `bodies` and `joints` input: one line per problem, naming the field and its YAML
line (exit 2 from the CLI)."""

import pytest

from cdyn.engine.errors import SpecError
from cdyn.engine.spec.document import load_spec_text

GOOD = """\
cdyn: 1
parameters: {m: 1}
bodies:
  b:
    mass: m
    inertia: [1, 2, 3]
    position: fixed
"""


def problems(text):
    with pytest.raises(SpecError) as info:
        load_spec_text(text)
    return [(p.field, p.line, p.message) for p in info.value.problems]


def test_a_good_body_loads_with_its_coordinates_constraint_and_quantities():
    spec = load_spec_text(GOOD)
    assert spec.coordinates == ("b_p0", "b_p1", "b_p2", "b_p3")
    assert spec.constraint_names()[0] == ("bodies.b.unit_quaternion",)
    assert [b.name for b in spec.bodies] == ["b"]
    assert spec.initial.q == {"b_p0": 1, "b_p1": 0, "b_p2": 0, "b_p3": 0}


@pytest.mark.parametrize(("old", "new", "field", "line", "words"), [
    ("    inertia: [1, 2, 3]\n", "    inertia: [[1, 0, 2], [0, 1, 0], [0, 0, 1]]\n",
     "bodies.b.inertia", 6, "symmetric"),
    ("    position: fixed\n", "    position: somewhere\n", "bodies.b.position", 7,
     "free, fixed"),
    ("    mass: m\n", "    mass: m\n    colour: red\n", "bodies.b.colour", 6, "unknown key"),
    ("    mass: m\n", "", "bodies.b.mass", 5, "required"),
    ("    position: fixed\n", "    position: fixed\n    initial:\n      euler_rates: [1, 0, 0]\n",
     "bodies.b.initial.euler_rates", 9, "euler"),
    ("    position: fixed\n", "    position: fixed\n    initial:\n      orientation: "
     "{matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}\n", "bodies.b.initial.orientation", 9,
     "rotation matrix"),
    ("    position: fixed\n", "    position: fixed\njoints:\n  - {type: spherical, body: b, "
     "to: nobody}\n", "joints[0].to", 9, "unknown body 'nobody'"),
    ("    position: fixed\n", "    position: fixed\njoints:\n  - {type: hinge, body: b}\n",
     "joints[0].type", 9, "spherical, revolute"),
    ("    position: fixed\n", "    position: fixed\nmass: [1, 1, 1, 1]\n", "mass", 8,
     "together with `bodies`"),
])
def test_bad_input_names_the_field_and_line(old, new, field, line, words):
    assert old in GOOD
    found = problems(GOOD.replace(old, new))
    match = [p for p in found if p[0] == field]
    assert match, found
    assert match[0][1] == line and words in match[0][2], found
