"""The spec rules of the system's sections (specs/README.md), one test per rule:
mass, forces, potential, constraints, definitions, invariants, parameters and --set.

Problems are reported as ``FILE:LINE: field: message``; every test states the line and the
field it expects (counted by hand in the YAML text of the test) and the gist of the message
as the rules word it.
"""

from __future__ import annotations

import re

import pytest
import sympy as sp

from cdyn.engine.errors import SpecError
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import load_spec
from tests.helpers import write_spec
from tests.spec.helpers import (
    SOURCE,
    errors,
    load,
    only,
    t,
    x,
    x_dot,
    y,
    y_dot,
)

# --------------------------------------------------------------------------------------
# mass
# --------------------------------------------------------------------------------------


def test_mass_default_and_identity():
    assert load("coordinates: [x, y]\n").mass == sp.eye(2)
    spec = load("coordinates: [x, y]\nmass: identity\n")
    assert spec.mass == sp.eye(2) and spec.mass_kind == "identity"


def test_mass_diagonal():
    spec = load("coordinates: [x, y]\nparameters: {m: 2}\nmass: [m, 3]\n")
    m = sp.Symbol("m", real=True)
    assert spec.mass == sp.diag(m, 3)
    assert spec.mass_kind == "diagonal"


def test_mass_full():
    spec = load("coordinates: [x, y]\nmass: [[2, 1], [1, '2 + x**2']]\n")
    assert spec.mass == sp.Matrix([[2, 1], [1, 2 + x**2]])
    assert spec.mass_kind == "full"


def test_mass_diagonal_wrong_length_refused():
    only(errors("coordinates: [x, y]\nmass: [1, 2, 3]\n"), 2, "mass", "2 entries.*got 3")


def test_mass_full_wrong_shape_refused():
    text = """\
        coordinates: [x, y]
        mass:
          - [1, 0]
          - [0, 1, 2]
    """
    lines = errors(text)
    assert len(lines) == 1
    assert re.match(rf"{SOURCE}:(2|3): mass: .*2x2", lines[0]), lines


def test_mass_three_rows_for_two_coordinates_refused():
    only(errors("coordinates: [x, y]\nmass: [[1, 0], [0, 1], [0, 0]]\n"), 2, "mass", "2x2")


def test_mass_mixed_rows_refused():
    only(errors("coordinates: [x, y]\nmass: [1, [0, 1]]\n"), 2, "mass", "rows")


def test_mass_word_other_than_identity_refused():
    only(errors("coordinates: [x, y]\nmass: unit\n"), 2, "mass", "identity")


def test_mass_asymmetric_refused():
    only(errors("coordinates: [x, y]\nmass: [[1, x], [y, 1]]\n"), 2, "mass", "not symmetric")


def test_mass_symmetry_is_checked_symbolically():
    # sin(x)**2 and 1 - cos(x)**2 are the same function: symmetric.
    spec = load("coordinates: [x, y]\nmass: [[3, 'sin(x)**2'], ['1 - cos(x)**2', 3]]\n")
    assert spec.mass[0, 1] == sp.sin(x) ** 2
    assert sp.simplify(spec.mass[1, 0] - spec.mass[0, 1]) == 0
    spec = load("coordinates: [x, y]\nmass: [[9, '(x + 1)**2'], ['x**2 + 2*x + 1', 9]]\n")
    assert spec.mass_kind == "full"


def test_mass_indefinite_constant_refused():
    # eigenvalues of [[1, 2], [2, 1]] are 3 and -1
    only(errors("coordinates: [x, y]\nmass: [[1, 2], [2, 1]]\n"), 2, "mass",
         "not positive definite")


@pytest.mark.parametrize("entries", ["[m, 1]", "[0, 1]", "[[1, 0], [0, m]]"])
def test_mass_non_positive_constant_refused(entries):
    text = f"coordinates: [x, y]\nparameters: {{m: -1}}\nmass: {entries}\n"
    only(errors(text), 3, "mass", "not positive definite")


def test_mass_with_velocities_refused():
    lines = errors("coordinates: [x, y]\nmass: [[1, 0], [0, '1 + y_dot**2']]\n")
    only(lines, 2, "mass[1][1]", "velocities.*y_dot")
    only(errors("coordinates: [x, y]\nmass: [x_dot, 1]\n"), 2, "mass[0]", "velocities.*x_dot")


# --------------------------------------------------------------------------------------
# forces, potential, constraints, definitions
# --------------------------------------------------------------------------------------


def test_forces_list():
    spec = load("coordinates: [x, y]\nparameters: {k: 2}\nforces: ['-k*x', '-y_dot']\n")
    k = sp.Symbol("k", real=True)
    assert spec.forces == sp.Matrix([-k * x, -y_dot])


def test_forces_default_zero():
    assert load("coordinates: [x, y]\n").forces == sp.zeros(2, 1)


@pytest.mark.parametrize("entries", ["[1]", "[1, 2, 3]"])
def test_forces_list_wrong_count_refused(entries):
    count = entries.count(",") + 1
    only(errors(f"coordinates: [x, y]\nforces: {entries}\n"), 2, "forces",
         f"needs 2 entries.*got {count}")


def test_forces_mapping_fills_zero():
    spec = load("coordinates: [x, y, z]\nforces: {y: -y}\n")
    assert spec.forces == sp.Matrix([0, -y, 0])


def test_forces_mapping_unknown_coordinate_refused():
    text = """\
        coordinates: [x, y]
        forces:
          x: -x
          z: 1
    """
    only(errors(text), 4, "forces.z", "unknown coordinate 'z'")


def test_forces_bad_expression_reports_the_entry():
    text = "coordinates: [x, y]\nforces:\n  - -x\n  - y^2\n"
    only(errors(text), 4, "forces[1]", r"operator '\^' is not allowed")


def test_holonomic_constraint_with_velocities_refused_naming_the_entry():
    text = """\
        coordinates: [x, y]
        constraints:
          holonomic:
            - x - y
            - x_dot - y
    """
    line = only(errors(text), 5, "constraints.holonomic[1]", "velocities")
    assert "x_dot" in line and "nonholonomic" in line


def test_velocity_free_nonholonomic_entry_becomes_holonomic_with_warning():
    text = """\
        coordinates: [x, y]
        constraints:
          nonholonomic:
            - x - y**2
            - y_dot - x*x_dot
    """
    spec = load(text)
    assert spec.holonomic == (x - y**2,)
    assert spec.nonholonomic == (y_dot - x * x_dot,)
    assert len(spec.warnings) == 1
    warning = spec.warnings[0]
    assert warning.startswith(f"{SOURCE}:4: constraints.nonholonomic[0]: ")
    assert "holonomic" in warning and "velocit" in warning


def test_constraints_keep_their_order():
    spec = load("coordinates: [x, y]\nconstraints:\n  holonomic: [x, y, 'x + y - t']\n")
    assert spec.holonomic == (x, y, x + y - t)


def test_identically_zero_constraint_refused():
    only(errors("coordinates: [x, y]\nconstraints:\n  holonomic: ['x - x']\n"), 3,
         "constraints.holonomic[0]", "identically zero")


def test_definitions_ordered_and_usable():
    text = """\
        coordinates: [x, y]
        definitions:
          r2: x**2 + y**2
          r4: r2**2
          v2: x_dot**2 + y_dot**2 + t
        forces: [-r4, v2]
        constraints:
          holonomic: [r2 - 1]
    """
    spec = load(text)
    assert list(spec.definitions) == ["r2", "r4", "v2"]
    assert spec.forces == sp.Matrix([-((x**2 + y**2) ** 2), x_dot**2 + y_dot**2 + t])
    assert spec.holonomic == (x**2 + y**2 - 1,)


def test_definitions_must_come_before_use():
    text = "coordinates: [x]\ndefinitions:\n  r4: r2**2\n  r2: x**2\n"
    only(errors(text), 3, "definitions.r4", "undeclared name 'r2'")


def test_potential_adds_minus_gradient_to_Q_and_energy_invariant():
    text = """\
        coordinates: [x, y]
        parameters: {k: 3}
        potential: k*x**2/2 + y**4
        forces: [0, -y_dot]
    """
    spec = load(text)
    k = sp.Symbol("k", real=True)
    V = k * x**2 / 2 + y**4
    assert spec.potential == V
    assert spec.forces == sp.Matrix([0, -y_dot])  # as written
    Q = ConstrainedSystem(spec).Q
    assert (Q - sp.Matrix([-k * x, -y_dot - 4 * y**3])).expand() == sp.zeros(2, 1)
    # The damping force does work: the energy is the run's balance, not an invariant.
    assert "energy" not in spec.invariants
    assert sp.expand(ConstrainedSystem(spec).energy - ((x_dot**2 + y_dot**2) / 2 + V)) == 0


def test_energy_uses_the_mass_matrix():
    spec = load("coordinates: [x, y]\nparameters: {m: 2}\nmass: [m, 4]\npotential: x*y\n")
    m = sp.Symbol("m", real=True)
    expected = m * x_dot**2 / 2 + 2 * y_dot**2 + x * y
    assert sp.expand(spec.invariants["energy"] - expected) == 0


def test_no_energy_invariant_without_potential():
    assert "energy" not in load("coordinates: [x]\nforces: [-x]\n").invariants


def test_potential_with_velocities_refused():
    only(errors("coordinates: [x]\npotential: x_dot**2\n"), 2, "potential", "velocities")


def test_invariants_are_parsed():
    spec = load("coordinates: [x]\ninvariants:\n  H: x_dot**2/2 + x**2/2\n")
    assert spec.invariants == {"H": x_dot**2 / 2 + x**2 / 2}


# --------------------------------------------------------------------------------------
# parameters and --set
# --------------------------------------------------------------------------------------


def test_parameters_as_expressions_of_earlier_parameters():
    text = """\
        coordinates: [x]
        parameters:
          a: pi/6
          b: 2*a
          c: sqrt(2)*b
          d: 0.1
    """
    spec = load(text)
    assert spec.parameter_values == {"a": sp.pi / 6, "b": sp.pi / 3,
                                     "c": sp.sqrt(2) * sp.pi / 3, "d": sp.Rational(1, 10)}
    assert list(spec.parameters) == ["a", "b", "c", "d"]
    assert spec.parameters["a"] == sp.Symbol("a", real=True)  # parameters stay symbolic


def test_parameters_may_not_use_later_parameters():
    text = "coordinates: [x]\nparameters:\n  b: 2*a\n  a: 1\n"
    only(errors(text), 3, "parameters.b", "undeclared name 'a'")


def test_parameters_may_not_use_coordinates():
    only(errors("coordinates: [x]\nparameters:\n  b: 2*x\n"), 3, "parameters.b", "'x'")


def test_set_overrides_a_parameter_and_its_dependents(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x]
        parameters:
          k1: 1
          k2: 3*k1
    """, "sys.yaml")
    spec = load_spec(path, {"k1": "2"})
    assert spec.parameter_values == {"k1": 2, "k2": 6}
    assert load_spec(path, {"k2": "pi/4"}).parameter_values == {"k1": 1, "k2": sp.pi / 4}
    assert load_spec(path).parameter_values == {"k1": 1, "k2": 3}


def test_set_unknown_name_refused(tmp_path):
    path = write_spec(tmp_path, "coordinates: [x]\nparameters:\n  kappa: 1\n", "sys.yaml")
    with pytest.raises(SpecError) as info:
        load_spec(path, {"kapa": "2"})
    line = only(info.value.lines(), None, "--set kapa", "no parameter named 'kapa'",
                source=str(path))
    assert "kappa" in line


def test_set_unknown_name_refused_when_no_parameters(tmp_path):
    path = write_spec(tmp_path, "coordinates: [x]\n", "sys.yaml")
    with pytest.raises(SpecError) as info:
        load_spec(path, {"k": "2"})
    only(info.value.lines(), None, "--set k", "no parameter named 'k'", source=str(path))


@pytest.mark.parametrize(("value", "pattern"), [("x", "x"), ("1/0", "undefined"),
                                                ("__import__('os')", "unknown function")])
def test_set_bad_value_refused(tmp_path, value, pattern):
    path = write_spec(tmp_path, "coordinates: [x]\nparameters:\n  k: 1\n", "sys.yaml")
    with pytest.raises(SpecError) as info:
        load_spec(path, {"k": value})
    only(info.value.lines(), None, "--set k", pattern, source=str(path))
