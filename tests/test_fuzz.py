"""Fuzzing the parser and the loader (issue #9), bounded.

Properties, for random text, random token sequences of the expression grammar and random
YAML mappings: nothing but cdyn's own errors comes out, no example takes more than
PER_EXAMPLE seconds, and nothing is executed (a marker file named by payload tokens never
appears). tests/fuzz/fuzz_expressions.py is the same harness for atheris (coverage-guided);
test_atheris_harness runs it for a fixed number of iterations.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sympy as sp
import yaml
from cdyn.engine.errors import ExpressionError, SpecError
from cdyn.engine.expressions import parse_expression
from cdyn.engine.spec import load_spec_text
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

PER_EXAMPLE = 2.0
MARKER = Path("/tmp") / "cdyn-test-fuzz-marker"
NAMES = {name: sp.Symbol(name, real=True) for name in ("x", "y", "x_dot", "y_dot", "t", "k")}
TOKENS = ["x", "y", "x_dot", "k", "t", "pi", "e", "1", "2", "9", "0.5", "1e308", "10", "(",
          ")", "+", "-", "*", "/", "**", ",", "sin(", "exp(", "log(", "sqrt(", "Max(",
          "atan2(", "factorial(", "lambda", ":", "[", "]", ".", "__class__", "__import__(",
          "'os'", f"'{MARKER}'", "open(", "eval(", "=", ":=", "if", "else", "for", "in", "*",
          "^", "%", "<", "and", "not", "f'", "{", "}", " ", "\n", ";", "\x00", "é", "\u2212"]
SETTINGS = settings(max_examples=300, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def _timed(fn):
    start = time.perf_counter()
    try:
        return fn()
    finally:
        assert time.perf_counter() - start < PER_EXAMPLE
        assert not MARKER.exists()


def _parse(text: str) -> None:
    try:
        value = _timed(lambda: parse_expression(text, NAMES))
    except ExpressionError:
        return
    assert isinstance(value, sp.Expr)
    assert not value.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I)
    assert value.free_symbols <= set(NAMES.values())


@SETTINGS
@given(st.text(max_size=200))
def test_fuzz_parser_unicode_text(text):
    _parse(text)


@SETTINGS
@given(st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=120))
def test_fuzz_parser_ascii_text(text):
    _parse(text)


@SETTINGS
@given(st.lists(st.sampled_from(TOKENS), max_size=40).map("".join))
def test_fuzz_parser_grammar_tokens(text):
    _parse(text)


def _load(text: str) -> None:
    try:
        spec = _timed(lambda: load_spec_text(text))
    except SpecError as exc:
        assert exc.problems and all(p.field and p.message for p in exc.problems)
        # one line per problem: no line break in a field or a message (issue #9)
        assert len(str(exc).splitlines()) == len(exc.problems), str(exc)
        return
    assert spec.n >= 1


scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                    st.text(max_size=20), st.sampled_from(TOKENS))
keys = st.one_of(st.sampled_from(["coordinates", "parameters", "forces", "mass", "initial",
                                  "simulate", "constraints", "holonomic", "q", "q_dot",
                                  "t_end", "rtol", "x", "y", "k", "samples", "output"]),
                 st.text(max_size=8))
documents = st.recursive(scalars, lambda children: st.one_of(
    st.lists(children, max_size=4), st.dictionaries(keys, children, max_size=5)), max_leaves=20)


@SETTINGS
@given(st.dictionaries(keys, documents, max_size=6))
def test_fuzz_loader_random_mappings(doc):
    _load(yaml.safe_dump(doc))


@SETTINGS
@given(st.dictionaries(keys, documents, max_size=6))
def test_fuzz_loader_random_mappings_with_coordinates(doc):
    doc = {"coordinates": ["x", "y"], **doc}
    _load(json.dumps(doc))  # JSON is YAML (flow style, quoted keys)


@SETTINGS
@given(st.text(max_size=300))
def test_fuzz_loader_random_text(text):
    _load(text)


@SETTINGS
@given(st.binary(max_size=300))
def test_fuzz_loader_random_bytes(raw):
    from cdyn.engine.yaml_source import parse_spec_text
    try:
        _timed(lambda: parse_spec_text(raw))
    except SpecError:
        pass


def test_atheris_harness():
    pytest.importorskip("atheris", reason="atheris is not installed (pip install atheris; "
                        "wheels exist for CPython 3.11 on x86-64 Linux)")
    harness = Path(__file__).parent / "fuzz" / "fuzz_expressions.py"
    result = subprocess.run([sys.executable, str(harness), "-atheris_runs=3000", "-seed=9"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Done 3000" in result.stderr
