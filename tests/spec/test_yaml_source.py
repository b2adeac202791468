"""The strict YAML reader (specs/README.md), one test per rule: numbers read from
their text, duplicate keys, anchors, tags, nesting, size and encoding limits.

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
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import hang_limit
from tests.spec.helpers import (
    FAST,
    FORMAT,
    MIB,
    SOURCE,
    errors,
    find,
    load,
    only,
)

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


# Regression: `k: 010` is ten (YAML 1.1 would read it as octal 8); numbers are read from
# their text.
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
    assert time.perf_counter() - start < hang_limit(FAST)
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
    assert time.perf_counter() - start < hang_limit(FAST)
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


# Regression: flow nesting 10,000 deep is refused by the nesting cap within 2 s, not by
# a recursion in the YAML reader.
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
    assert time.perf_counter() - start < hang_limit(FAST)
    only(info.value.lines(), None, "file", "too large", source=str(path))


def test_file_of_exactly_1_mib_is_not_refused_for_size(tmp_path):
    path = tmp_path / "edge.yaml"
    path.write_bytes(b"@" + b"x" * (MIB - 1))  # invalid YAML from the first byte: fast
    with pytest.raises(SpecError) as info:
        load_spec(path)
    text = "\n".join(info.value.lines())
    assert "too large" not in text and "invalid YAML" in text


# Regression: spec text (not only a file) over 1 MiB is refused for its size.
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
