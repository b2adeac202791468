"""The strict YAML reader and the spec rules (specs/README.md), one test per rule.

Problems are reported as ``FILE:LINE: field: message``; every test states the line and the
field it expects (counted by hand in the YAML text of the test) and the gist of the message
as the rules word it.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import time

import pytest
import sympy as sp
import yaml

from cdyn.engine.errors import SpecError
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import load_spec, load_spec_text

SOURCE = "s.yaml"
MIB = 1 << 20
FAST = 0.5

x, y, z = sp.symbols("x y z", real=True)
x_dot, y_dot = sp.symbols("x_dot y_dot", real=True)
t = sp.Symbol("t", real=True)


def load(text: str, overrides=None):
    return load_spec_text(textwrap.dedent(text), SOURCE, overrides)


def errors(text: str, overrides=None) -> list[str]:
    with pytest.raises(SpecError) as info:
        load(text, overrides)
    lines = info.value.lines()
    assert str(info.value) == "\n".join(lines)
    return lines


def find(lines: list[str], line: int | None, field: str, pattern: str,
         source: str = SOURCE) -> str:
    """The one reported problem at ``source:line: field:`` whose message matches."""
    prefix = f"{source}:{line}: {field}: " if line is not None else f"{source}: {field}: "
    hits = [entry for entry in lines
            if entry.startswith(prefix) and re.search(pattern, entry[len(prefix):])]
    assert hits, f"expected {prefix!r} + /{pattern}/ among:\n" + "\n".join(lines)
    return hits[0]


def only(lines: list[str], line: int | None, field: str, pattern: str,
         source: str = SOURCE) -> str:
    assert len(lines) == 1, lines
    return find(lines, line, field, pattern, source)


FORMAT = re.compile(r"^(?P<file>[^:]+)(?::(?P<line>\d+))?: (?P<field>[^:]+): (?P<message>.+)$")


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
# YAML 1.1 quirks: numbers are read from the text
# --------------------------------------------------------------------------------------


def test_yaml11_reads_1e_minus_10_as_a_string():
    # The premise of the rule: PyYAML (YAML 1.1) does not resolve 1e-10 as a float.
    assert yaml.safe_load("k: 1e-10")["k"] == "1e-10"


@pytest.mark.parametrize("written", ["1e-10", "'1e-10'", '"1e-10"', "1.0e-10", "0.0000000001"])
def test_numeric_strings_are_numbers(written):
    spec = load(f"coordinates: [x]\nparameters:\n  k: {written}\n")
    assert spec.parameter_values["k"] == sp.Rational(1, 10**10)


def test_tolerance_1e_minus_10_works():
    spec = load("""\
        coordinates: [x]
        initial:
          tolerance: 1e-10
        simulate:
          rtol: 1e-9
          atol: 1e-14
    """)
    assert spec.initial.tolerance == 1e-10
    assert spec.simulate.rtol == 1e-9
    assert spec.simulate.atol == 1e-14


@pytest.mark.parametrize("word", ["no", "yes", "on", "off", "true", "False"])
def test_yaml_boolean_as_coordinate_refused_with_hint(word):
    line = only(errors(f"coordinates: [x, {word}]\n"), 1, "coordinates[1]", "boolean")
    assert "yes/no" in line


def test_quoted_no_is_a_name():
    assert load("coordinates: [x, 'no']\n").coordinates == ("x", "no")


def test_yaml_boolean_as_expression_refused_with_hint():
    line = only(errors("coordinates: [x]\nforces: [yes]\n"), 2, "forces[0]", "boolean")
    assert "quote" in line


def test_leading_zero_is_not_octal_in_simulate():
    assert load("coordinates: [x]\nsimulate:\n  t_end: 010\n").simulate.t_end == 10.0


# regression (issue #2): formerly a strict xfail ("BUG: `k: 010` (a YAML number) is re...")
def test_leading_zero_parameter_is_ten():
    assert load("coordinates: [x]\nparameters:\n  k: 010\n").parameter_values["k"] == 10


def test_leading_zero_parameter_is_never_octal():
    try:
        value = load("coordinates: [x]\nparameters:\n  k: 010\n").parameter_values["k"]
    except SpecError:
        return
    assert value != 8


# --------------------------------------------------------------------------------------
# strict YAML
# --------------------------------------------------------------------------------------


def test_duplicate_keys_refused_with_both_lines():
    text = """\
        coordinates: [x]
        parameters:
          k: 1
          j: 2
          k: 3
    """
    only(errors(text), 5, "parameters.k", r"duplicate key 'k' \(first on line 3\)")


def test_duplicate_top_level_keys_refused():
    text = "coordinates: [x]\nforces: [1]\nforces: [2]\n"
    only(errors(text), 3, "forces", r"duplicate key 'forces' \(first on line 2\)")


@pytest.mark.parametrize(
    ("text", "line", "field", "hint"),
    [
        ("coordinates: [x]\nforse: [1]\n", 2, "forse", "forces"),
        ("coordinates: [x]\nparamters: {k: 1}\n", 2, "paramters", "parameters"),
        ("coordinates: [x]\nsimulate:\n  t_edn: 3\n", 3, "simulate.t_edn", "t_end"),
        ("coordinates: [x]\ninitial:\n  toleranse: 1\n", 3, "initial.toleranse", "tolerance"),
        ("coordinates: [x]\nconstraints:\n  holonomc: [x]\n", 3, "constraints.holonomc",
         "holonomic"),
        ("coordinates: [x]\noutput:\n  sample: 3\n", 3, "output.sample", "samples"),
    ],
)
def test_unknown_keys_refused_with_did_you_mean(text, line, field, hint):
    key = field.rsplit(".", 1)[-1]
    only(errors(text), line, field, f"unknown key '{key}'; did you mean '{hint}'\\?")


def test_unknown_key_without_close_match_lists_the_keys():
    line = only(errors("coordinates: [x]\nqqqq: 1\n"), 2, "qqqq", "unknown key 'qqqq'")
    assert "coordinates" in line and "did you mean" not in line


def test_anchors_refused():
    only(errors("coordinates: &c [x]\n"), 1, "yaml", "anchors")


def test_aliases_refused():
    lines = errors("coordinates: &c [x]\ndescription: *c\n")
    find(lines, 1, "yaml", "anchors")
    find(lines, 2, "yaml", "aliases")


def test_alias_bomb_refused_fast():
    rows = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 10):
        prev, cur = chr(ord("a") + i - 1), chr(ord("a") + i)
        rows.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    text = "\n".join(rows) + "\ncoordinates: [x]\n"
    start = time.perf_counter()
    lines = errors(text)
    assert time.perf_counter() - start < FAST
    find(lines, 1, "yaml", "anchors")
    find(lines, 2, "yaml", "aliases")


def test_self_referential_alias_refused():
    lines = errors("coordinates: [x]\ndescription: &a [*a]\n")
    find(lines, 2, "yaml", "anchors|aliases")


def test_merge_key_with_alias_refused():
    text = "base: &b {x: 1}\ncoordinates: [x]\nforces:\n  <<: *b\n"
    lines = errors(text)
    find(lines, 1, "yaml", "anchors")
    find(lines, 4, "yaml", "aliases")


@pytest.mark.parametrize(
    "value",
    ["!!python/object/apply:os.system ['true']", "!!python/name:os.system ''",
     "!!python/object/new:os.system ['true']", "!!python/tuple [1, 2]"],
)
def test_python_tags_refused(value):
    only(errors(f"coordinates: [x]\nforces: [{value}]\n"), 2, "yaml", "tags are not allowed")


@pytest.mark.parametrize("tag", ["!foo", "!<tag:example.com,2000:x>", "!!binary", "!"])
def test_custom_tags_refused(tag):
    only(errors(f"coordinates: [x]\ndescription: {tag} aGk=\n"), 2, "yaml",
         "tags are not allowed")


def test_non_scalar_keys_refused():
    lines = errors("coordinates: [x]\n? [a, b]\n: 1\n")
    find(lines, 2, "spec", "keys must be plain names")


@pytest.mark.parametrize("depth", [33, 40, 200])
def test_deep_flow_nesting_refused(depth):
    text = "coordinates: [x]\ndescription: " + "[" * depth + "]" * depth + "\n"
    start = time.perf_counter()
    lines = errors(text)
    assert time.perf_counter() - start < FAST
    assert len(lines) == 1 and "nested too deeply" in lines[0], lines


def test_deep_block_nesting_refused():
    text = "coordinates: [x]\nequilibria:\n" + "".join(
        "  " * (i + 1) + f"k{i}:\n" for i in range(40))
    lines = errors(text)
    assert len(lines) == 1 and "nested too deeply" in lines[0], lines
    assert FORMAT.match(lines[0])


def test_moderate_nesting_is_fine_for_the_reader():
    # 30 levels is within the reader's bound; the spec layer then refuses the value.
    text = "coordinates: [x]\ndescription: " + "[" * 30 + "]" * 30 + "\n"
    lines = errors(text)
    only(lines, 2, "description", "must be a string")


# regression (issue #2): formerly a strict xfail ("BUG: deep flow nesting is refused o...")
def test_deep_flow_nesting_within_the_cap_is_refused_fast():
    code = textwrap.dedent("""
        from cdyn.engine.spec.yaml_source import parse_spec_text
        from cdyn.engine.errors import SpecError
        try:
            parse_spec_text("coordinates: [x]\\ndescription: " + "[" * 10000 + "]" * 10000)
        except SpecError as exc:
            print("refused:", exc)
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=2)
    assert "nested too deeply" in result.stdout


def test_file_over_1_mib_refused(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_bytes(b"coordinates: [x]\n" + b"#" * MIB)
    start = time.perf_counter()
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert time.perf_counter() - start < FAST
    only(info.value.lines(), None, "file", "too large", source=str(path))


def test_file_of_exactly_1_mib_is_not_refused_for_size(tmp_path):
    path = tmp_path / "edge.yaml"
    path.write_bytes(b"@" + b"x" * (MIB - 1))  # invalid YAML from the first byte: fast
    with pytest.raises(SpecError) as info:
        load_spec(path)
    text = "\n".join(info.value.lines())
    assert "too large" not in text and "invalid YAML" in text


# regression (issue #2): formerly a strict xfail ("BUG: load_spec_text (and parse_spec...")
def test_text_over_1_mib_refused():
    with pytest.raises(SpecError, match="too large"):
        load_spec_text("@" + "x" * (MIB + 10))


@pytest.mark.parametrize(
    ("raw", "pattern"),
    [
        (b"\x00\x01\x02binary\xff", "not a text file"),
        (b"coordinates: [x]\n\x00", "not a text file"),
        (b"\xff\xfe\xfa\xfb junk", "not valid UTF-8"),
        (b"coordinates: [x]\nname: \xc3\x28\n", "not valid UTF-8"),
    ],
)
def test_binary_junk_and_invalid_utf8_refused(tmp_path, raw, pattern):
    path = tmp_path / "junk.yaml"
    path.write_bytes(raw)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    only(info.value.lines(), None, "file", pattern, source=str(path))


@pytest.mark.parametrize("text", ["", "\n\n", "# just a comment\n"])
def test_empty_spec_refused(text):
    only(errors(text), None, "file", "empty")


def test_empty_document_refused():
    lines = errors("---\n")
    assert len(lines) == 1 and re.search("empty|null", lines[0]), lines


def test_empty_file_refused(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_bytes(b"")
    with pytest.raises(SpecError) as info:
        load_spec(path)
    only(info.value.lines(), None, "file", "empty", source=str(path))


def test_multiple_documents_refused():
    only(errors("coordinates: [x]\n---\ncoordinates: [y]\n"), None, "file",
         "exactly one YAML document")


def test_nonexistent_file_refused(tmp_path):
    path = tmp_path / "missing.yaml"
    with pytest.raises(SpecError) as info:
        load_spec(path)
    only(info.value.lines(), None, "file", "cannot read", source=str(path))


@pytest.mark.parametrize(("text", "kind"), [("- x\n", "list"), ("hello\n", "string"),
                                            ("42\n", "number")])
def test_root_must_be_a_mapping(text, kind):
    only(errors(text), 1, "spec", f"must be a mapping.*{kind}")


def test_invalid_yaml_reports_the_line():
    lines = errors("coordinates: [x]\nforces: [1, 2\nmass: identity\n")
    assert len(lines) == 1 and lines[0].startswith(f"{SOURCE}:") and "invalid YAML" in lines[0]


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
    assert "energy" in spec.invariants
    assert sp.expand(spec.invariants["energy"] - ((x_dot**2 + y_dot**2) / 2 + V)) == 0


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


def _spec_file(tmp_path, text: str, name: str = "sys.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_set_overrides_a_parameter_and_its_dependents(tmp_path):
    path = _spec_file(tmp_path, """\
        coordinates: [x]
        parameters:
          k1: 1
          k2: 3*k1
    """)
    spec = load_spec(path, {"k1": "2"})
    assert spec.parameter_values == {"k1": 2, "k2": 6}
    assert load_spec(path, {"k2": "pi/4"}).parameter_values == {"k1": 1, "k2": sp.pi / 4}
    assert load_spec(path).parameter_values == {"k1": 1, "k2": 3}


def test_set_unknown_name_refused(tmp_path):
    path = _spec_file(tmp_path, "coordinates: [x]\nparameters:\n  kappa: 1\n")
    with pytest.raises(SpecError) as info:
        load_spec(path, {"kapa": "2"})
    line = only(info.value.lines(), None, "--set kapa", "no parameter named 'kapa'",
                source=str(path))
    assert "kappa" in line


def test_set_unknown_name_refused_when_no_parameters(tmp_path):
    path = _spec_file(tmp_path, "coordinates: [x]\n")
    with pytest.raises(SpecError) as info:
        load_spec(path, {"k": "2"})
    only(info.value.lines(), None, "--set k", "no parameter named 'k'", source=str(path))


@pytest.mark.parametrize(("value", "pattern"), [("x", "x"), ("1/0", "undefined"),
                                                ("__import__('os')", "unknown function")])
def test_set_bad_value_refused(tmp_path, value, pattern):
    path = _spec_file(tmp_path, "coordinates: [x]\nparameters:\n  k: 1\n")
    with pytest.raises(SpecError) as info:
        load_spec(path, {"k": value})
    only(info.value.lines(), None, "--set k", pattern, source=str(path))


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
    path = _spec_file(tmp_path, """\
        coordinates: [x, t]
        parameters:
          k: 1
          k: 2
    """, name="fmt.yaml")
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
