"""The optional `units` section: keys t, coordinates and parameters; plain unit texts.

Refusals are checked through the CLI (exit 2, the field ``units.NAME`` and its YAML line).
"""

from __future__ import annotations

import pytest

from cdyn.engine.errors import SpecError
from cdyn.engine.spec.document import load_spec_text
from tests.helpers import cli_code_out, write_spec

#: A projectile: two coordinates, two parameters; the units section is appended.
BASE = """\
coordinates: [x, y]
parameters: {g: 9.81, m: 2}
mass: [m, m]
forces: [0, -m*g]
initial: {q: {x: 0, y: 0}, q_dot: {x: 3, y: 4}}
simulate: {t_end: 0.5}
"""
#: The line of the first entry of a block `units:` section appended to BASE.
FIRST_UNIT_LINE = BASE.count("\n") + 2


def test_units_are_read_as_written_time_first():
    spec = load_spec_text(BASE + "units: {x: m, y: m, g: m/s^2, m: kg, t: s}\n")
    assert spec.units == {"t": "s", "x": "m", "y": "m", "g": "m/s^2", "m": "kg"}
    assert list(spec.units)[0] == "t"


def test_no_units_section_gives_an_empty_map():
    assert load_spec_text(BASE).units == {}
    assert load_spec_text(BASE + "units:\n").units == {}


def test_a_unit_is_text_never_an_expression():
    """'1' (dimensionless) and 'kg*m^2' stay the text written; surrounding blanks go."""
    spec = load_spec_text(BASE + "units:\n  x: 1\n  m: ' kg*m^2 '\n")
    assert spec.units == {"x": "1", "m": "kg*m^2"}


@pytest.mark.parametrize("entry, field, words", [
    ("tt: s", "units.tt", "did you mean 't'?"),
    ("gg: m/s^2", "units.gg", "did you mean 'g'?"),
    ("x_dot: m/s", "units.x_dot", "follows from 'x' and 't'"),
    ("k: N", "units.k", "expected one of: t, x, y, g, m"),
    ("x: ''", "units.x", "must not be empty"),
    ("x: '$m$'", "units.x", "plain printable text"),
    ("x: '[q]'", "units.x", "plain printable text"),
    ("x: yes", "units.x", "must be a unit text"),
    ("x: [m]", "units.x", "must be a string"),
    ("x: " + "m" * 41, "units.x", "at most 40 characters"),
])
def test_a_bad_entry_exits_2_naming_the_field_and_its_line(tmp_path, entry, field, words):
    spec = write_spec(tmp_path, BASE + "units:\n  t: s\n  " + entry + "\n")
    code, out = cli_code_out("check", spec)
    assert code == 2, out
    line = FIRST_UNIT_LINE + 1
    assert f"{spec}:{line}: {field}:" in out, out
    assert words in out, out
    assert "Traceback" not in out


def test_every_bad_entry_is_reported_at_once():
    with pytest.raises(SpecError) as info:
        load_spec_text(BASE + "units:\n  tt: s\n  x: m\n  gg: kg\n")
    fields = [(p.field, p.line) for p in info.value.problems]
    assert fields == [("units.tt", FIRST_UNIT_LINE), ("units.gg", FIRST_UNIT_LINE + 2)]


def test_units_must_be_a_mapping(tmp_path):
    spec = write_spec(tmp_path, BASE + "units: [s, m]\n")
    code, out = cli_code_out("check", spec)
    assert code == 2 and f"{spec}:{FIRST_UNIT_LINE - 1}: units: must be a mapping" in out, out
