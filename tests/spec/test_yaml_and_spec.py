"""The spec rules (specs/README.md) of the document as a whole, one test per rule:
version, name, coordinates, names, initial data, simulate, output, and all problems
reported together. The YAML reader: test_yaml_source.py; the system's sections:
test_spec_system.py.

Problems are reported as ``FILE:LINE: field: message``; every test states the line and the
field it expects (counted by hand in the YAML text of the test) and the gist of the message
as the rules word it.
"""

from __future__ import annotations

import re

import pytest
import sympy as sp

from cdyn.engine.errors import SpecError
from cdyn.engine.spec.document import load_spec
from tests.helpers import write_spec
from tests.spec.helpers import (
    FORMAT,
    SOURCE,
    errors,
    find,
    load,
    only,
    y,
)

# --------------------------------------------------------------------------------------
# version, name, coordinates
# --------------------------------------------------------------------------------------


def test_version_1_and_default_accepted():
    assert load("cdyn: 1\ncoordinates: [x]\n").n == 1
    assert load("coordinates: [x]\n").n == 1


@pytest.mark.parametrize("version", ["2", "0", "-1", "100"])
def test_other_versions_refused(version):
    lines = errors(f"coordinates: [x]\ncdyn: {version}\n")
    only(lines, 2, "cdyn", f"version {version}\\b.*version 1")


@pytest.mark.parametrize("version", ["1.5", "one", "'v1'", "[1]"])
def test_non_integer_versions_refused(version):
    only(errors(f"cdyn: {version}\ncoordinates: [x]\n"), 1, "cdyn", "integer|number|version")


def test_name_defaults_to_the_file_stem(tmp_path):
    path = tmp_path / "double_pendulum-2.yaml"
    path.write_text("coordinates: [x]\n", encoding="utf-8")
    assert load_spec(path).name == "double_pendulum-2"
    assert load_spec(str(path)).source == str(path)


def test_name_given_overrides_the_stem(tmp_path):
    path = tmp_path / "file.yaml"
    path.write_text("name: ex01\ncoordinates: [x]\n", encoding="utf-8")
    assert load_spec(path).name == "ex01"


def test_name_must_be_file_name_safe():
    only(errors("name: a/b c\ncoordinates: [x]\n"), 1, "name", "file-name-safe")


def test_coordinates_required():
    lines = errors("parameters: {k: 1}\n")
    only(lines, None, "coordinates", "is required")


def test_coordinates_must_not_be_empty():
    only(errors("coordinates: []\n"), 1, "coordinates", "at least one coordinate")


def test_coordinates_must_be_a_list():
    only(errors("coordinates: x\n"), 1, "coordinates", "must be a list of names")


def test_velocities_are_named_with_dot():
    spec = load("coordinates: [x1, x2]\n")
    assert [str(s) for s in spec.q] == ["x1", "x2"]
    assert [str(s) for s in spec.q_dot] == ["x1_dot", "x2_dot"]
    assert all(s.is_real for s in spec.q + spec.q_dot)


# --------------------------------------------------------------------------------------
# names
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["1x", "x-y", "_a", "a.b", "x y", "é", "$x"])
def test_invalid_names_refused(name):
    only(errors(f"coordinates: [ok, '{name}']\n"), 1, "coordinates[1]", "not a valid name")


@pytest.mark.parametrize("name", ["lambda", "class", "import", "None", "def", "match"])
def test_keywords_refused(name):
    only(errors(f"coordinates: ['{name}']\n"), 1, "coordinates[0]", "keyword")


@pytest.mark.parametrize("name", ["t", "pi", "sin", "cos", "sqrt", "atan2", "Abs", "Min",
                                  "Max", "exp", "log"])
def test_reserved_names_refused(name):
    only(errors(f"coordinates: [x, {name}]\n"), 1, "coordinates[1]", "reserved")


@pytest.mark.parametrize("section", ["parameters", "definitions", "invariants"])
def test_reserved_names_refused_in_every_section(section):
    text = f"coordinates: [x]\n{section}:\n  t: 1\n  pi: 2\n"
    lines = errors(text)
    find(lines, 3, f"{section}.t", "reserved")
    find(lines, 4, f"{section}.pi", "reserved")


def test_dot_suffix_refused():
    lines = errors("coordinates: [x_dot]\nparameters:\n  k_dot: 1\n")
    find(lines, 1, "coordinates[0]", "_dot")
    find(lines, 3, "parameters.k_dot", "_dot")


def test_overlong_name_refused():
    only(errors(f"coordinates: [{'a' * 65}]\n"), 1, "coordinates[0]", "too long")


def test_duplicates_across_sections_refused():
    text = """\
        coordinates: [x, y, x]
        parameters:
          y: 1
          k: 2
        definitions:
          k: x**2
          r: x + y
        invariants:
          r: x
          x: 1
    """
    lines = errors(text)
    find(lines, 1, "coordinates[2]", "'x' is already declared as a coordinate")
    find(lines, 3, "parameters.y", "'y' is already declared as a coordinate")
    find(lines, 6, "definitions.k", "'k' is already declared as a parameter")
    find(lines, 9, "invariants.r", "'r' is already declared as a definition")
    find(lines, 10, "invariants.x", "'x' is already declared as a coordinate")
    assert len(lines) == 5


@pytest.mark.parametrize("name", ["e", "E", "I", "S", "N"])
def test_sympy_lookalike_names_are_ordinary(name):
    spec = load(f"""\
        coordinates: [{name}, y]
        forces: ["-{name}", "-{name}*y"]
    """)
    symbol = sp.Symbol(name, real=True)
    assert spec.q[0] == symbol
    assert spec.forces[0] == -symbol
    assert spec.forces[1] == -symbol * y
    assert not spec.forces.has(sp.E) and not spec.forces.has(sp.I)


# --------------------------------------------------------------------------------------
# initial, simulate, output
# --------------------------------------------------------------------------------------


def test_initial_values():
    text = """\
        coordinates: [x, y]
        parameters: {a: 2}
        initial:
          q: {x: a/2, y: pi}
          q_dot: {x: 0.5, y_dot: -1}
          guess: {x_dot: 3}
    """
    init = load(text).initial
    assert init.q == {"x": 1, "y": sp.pi}
    assert init.q_dot == {"x_dot": sp.Rational(1, 2), "y_dot": -1}
    assert init.guess == {"x_dot": 3}
    assert init.consistency == "project"
    assert init.tolerance == 1e-10


@pytest.mark.parametrize("value", ["project", "check"])
def test_initial_consistency_values(value):
    assert load(f"coordinates: [x]\ninitial:\n  consistency: {value}\n"
                ).initial.consistency == value


def test_initial_consistency_other_value_refused():
    only(errors("coordinates: [x]\ninitial:\n  consistency: maybe\n"), 3,
         "initial.consistency", "'project' or 'check'")


def test_initial_unknown_coordinate_refused():
    only(errors("coordinates: [x]\ninitial:\n  q: {z: 1}\n"), 3, "initial.q.z",
         "unknown coordinate 'z'")


def test_initial_values_must_be_constant():
    only(errors("coordinates: [x, y]\ninitial:\n  q: {x: y}\n"), 3, "initial.q.x", "'y'")


def test_simulate_defaults_and_values():
    assert load("coordinates: [x]\n").simulate.t_end == 10.0
    sim = load("""\
        coordinates: [x]
        simulate:
          t_start: 1
          t_end: 1990
          method: Radau
          formulation: baumgarte
          baumgarte: {alpha: 2, beta: 3}
          max_steps: 1000
    """).simulate
    assert (sim.t_start, sim.t_end, sim.method, sim.formulation) == (1, 1990, "Radau",
                                                                     "baumgarte")
    assert (sim.baumgarte_alpha, sim.baumgarte_beta, sim.max_steps) == (2, 3, 1000)


@pytest.mark.parametrize(("start", "end"), [(5, 5), (5, 4), (0, -1)])
def test_t_end_not_after_t_start_refused(start, end):
    text = f"coordinates: [x]\nsimulate:\n  t_start: {start}\n  t_end: {end}\n"
    only(errors(text), 4, "simulate.t_end", "greater than t_start")


def test_t_start_after_default_t_end_refused():
    lines = errors("coordinates: [x]\nsimulate:\n  t_start: 20\n")
    assert len(lines) == 1 and "simulate.t_end: " in lines[0] and "t_start" in lines[0]


def test_negative_tolerance_refused():
    only(errors("coordinates: [x]\ninitial:\n  tolerance: -1e-10\n"), 3, "initial.tolerance",
         "positive")


@pytest.mark.parametrize("key", ["rtol", "atol", "max_wall_time"])
@pytest.mark.parametrize("value", ["-1e-10", "0"])
def test_negative_simulate_tolerances_refused(key, value):
    only(errors(f"coordinates: [x]\nsimulate:\n  {key}: {value}\n"), 3, f"simulate.{key}",
         "positive")


def test_negative_baumgarte_refused():
    only(errors("coordinates: [x]\nsimulate:\n  baumgarte: {alpha: -1}\n"), 3,
         "simulate.baumgarte.alpha", ">= 0")


def test_unknown_method_refused_with_suggestion():
    only(errors("coordinates: [x]\nsimulate:\n  method: RK54\n"), 3, "simulate.method",
         "unknown method 'RK54'; did you mean 'RK45'")


def test_unknown_formulation_refused_with_suggestion():
    only(errors("coordinates: [x]\nsimulate:\n  formulation: baumgart\n"), 3,
         "simulate.formulation", "did you mean 'baumgarte'")


@pytest.mark.parametrize(
    "body", ["  samples: 10\n  every: 0.1\n", "  every: 0.1\n  times: [0, 1]\n",
             "  samples: 10\n  times: [0, 1]\n", "  samples: 10\n  every: 0.1\n  times: [1]\n"],
)
def test_output_two_of_samples_every_times_refused(body):
    lines = errors(f"coordinates: [x]\noutput:\n{body}")
    assert len(lines) == 1
    # the field `output` is the key on line 2, its value starts on line 3
    assert re.match(rf"{SOURCE}:(2|3): output: .*only one of samples, every, times", lines[0])


def test_output_values():
    assert load("coordinates: [x]\n").output.samples == 1001
    out = load("coordinates: [x]\noutput:\n  every: 0.05\n  include: [multipliers]\n").output
    assert (out.samples, out.every, out.include) == (None, 0.05, ("multipliers",))
    assert load("coordinates: [x]\noutput:\n  times: [0, 1, 2]\n").output.times == (0, 1, 2)


def test_output_times_must_increase():
    only(errors("coordinates: [x]\noutput:\n  times: [0, 2, 1]\n"), 3, "output.times",
         "increasing")


# --------------------------------------------------------------------------------------
# all problems together
# --------------------------------------------------------------------------------------


def test_all_problems_reported_together():
    text = """\
        cdyn: 3
        coordinates: [x, x]
        forces: [1, 2, 3]
        simulate:
          t_end: -1
          method: foo
        zzz: 1
    """
    lines = errors(text)
    find(lines, 1, "cdyn", "version 3")
    find(lines, 2, "coordinates[1]", "already declared")
    find(lines, 3, "forces", "got 3")
    find(lines, 5, "simulate.t_end", "greater than t_start")
    find(lines, 6, "simulate.method", "unknown method 'foo'")
    find(lines, 7, "zzz", "unknown key")
    assert len(lines) == 6
    numbers = [int(FORMAT.match(entry)["line"]) for entry in lines]
    assert numbers == sorted(numbers)


def test_every_problem_line_has_the_documented_format(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x, t]
        parameters:
          k: 1
          k: 2
    """, "fmt.yaml")
    with pytest.raises(SpecError) as info:
        load_spec(path)
    for entry in info.value.lines():
        match = FORMAT.match(entry)
        assert match and match["file"] == str(path) and match["line"], entry


def test_independent_problems_in_expressions_reported_together():
    text = """\
        coordinates: [x, y]
        parameters:
          k: w
        forces: [x^2, 'y % 2']
        constraints:
          holonomic: [x_dot]
        invariants:
          H: "'s'"
    """
    lines = errors(text)
    find(lines, 3, "parameters.k", "undeclared name 'w'")
    find(lines, 4, "forces[0]", r"'\^'")
    find(lines, 4, "forces[1]", "'%'")
    find(lines, 6, "constraints.holonomic[0]", "velocities")
    find(lines, 8, "invariants.H", "string literals")
    assert len(lines) == 5
