"""Fuzzing the parser and the loader, bounded.

Properties, for random text, random token sequences of the expression grammar and random
YAML mappings: nothing but cdyn's own errors comes out, no example takes more than
PER_EXAMPLE seconds, and nothing is executed (a marker file named by payload tokens never
appears). tests/fuzz/fuzz_expressions.py is the same harness for atheris (coverage-guided);
test_atheris_harness runs it for a fixed number of iterations.

Each property runs twice: EXAMPLES examples in the default suite, SLOW_EXAMPLES with
``-m slow`` (the same for the atheris iterations).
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
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdyn.engine.errors import ExpressionError, SpecError
from cdyn.engine.spec.document import load_spec_text
from cdyn.engine.spec.expressions import parse_expression
from tests.helpers import TESTS, hang_limit

PER_EXAMPLE = 2.0
MARKER = Path("/tmp") / "cdyn-test-fuzz-marker"
NAMES = {name: sp.Symbol(name, real=True) for name in ("x", "y", "x_dot", "y_dot", "t", "k")}
TOKENS = ["x", "y", "x_dot", "k", "t", "pi", "e", "1", "2", "9", "0.5", "1e308", "10", "(",
          ")", "+", "-", "*", "/", "**", ",", "sin(", "exp(", "log(", "sqrt(", "Max(",
          "atan2(", "factorial(", "lambda", ":", "[", "]", ".", "__class__", "__import__(",
          "'os'", f"'{MARKER}'", "open(", "eval(", "=", ":=", "if", "else", "for", "in", "*",
          "^", "%", "<", "and", "not", "f'", "{", "}", " ", "\n", ";", "\x00", "é", "\u2212"]
EXAMPLES = 300
SLOW_EXAMPLES = 3000
ATHERIS_RUNS = 3000
SLOW_ATHERIS_RUNS = 30000
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
#: The default run and a slow one with more examples, as a parameter of each property.
BUDGETS = pytest.mark.parametrize("examples", [
    pytest.param(EXAMPLES, id="default"),
    pytest.param(SLOW_EXAMPLES, id="slow", marks=pytest.mark.slow)])


def _fuzz(strategy, prop, examples: int) -> None:
    """Run ``prop`` on ``examples`` examples drawn from ``strategy``."""
    settings(SETTINGS, max_examples=examples)(given(strategy)(prop))()


def _timed(fn):
    start = time.perf_counter()
    try:
        return fn()
    finally:
        assert time.perf_counter() - start < hang_limit(PER_EXAMPLE)
        assert not MARKER.exists()


def _parse(text: str) -> None:
    try:
        value = _timed(lambda: parse_expression(text, NAMES))
    except ExpressionError:
        return
    assert isinstance(value, sp.Expr)
    assert not value.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I)
    assert value.free_symbols <= set(NAMES.values())


@BUDGETS
def test_fuzz_parser_unicode_text(examples):
    _fuzz(st.text(max_size=200), _parse, examples)


@BUDGETS
def test_fuzz_parser_ascii_text(examples):
    _fuzz(st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=120),
          _parse, examples)


@BUDGETS
def test_fuzz_parser_grammar_tokens(examples):
    _fuzz(st.lists(st.sampled_from(TOKENS), max_size=40).map("".join), _parse, examples)


def _load(text: str) -> None:
    try:
        spec = _timed(lambda: load_spec_text(text))
    except SpecError as exc:
        assert exc.problems and all(p.field and p.message for p in exc.problems)
        # one line per problem: no line break in a field or a message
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


@BUDGETS
def test_fuzz_loader_random_mappings(examples):
    _fuzz(st.dictionaries(keys, documents, max_size=6), lambda doc: _load(yaml.safe_dump(doc)),
          examples)


@BUDGETS
def test_fuzz_loader_random_mappings_with_coordinates(examples):
    # JSON is YAML (flow style, quoted keys)
    _fuzz(st.dictionaries(keys, documents, max_size=6),
          lambda doc: _load(json.dumps({"coordinates": ["x", "y"], **doc})), examples)


@BUDGETS
def test_fuzz_loader_random_text(examples):
    _fuzz(st.text(max_size=300), _load, examples)


def _parse_bytes(raw: bytes) -> None:
    from cdyn.engine.spec.yaml_source import parse_spec_text
    try:
        _timed(lambda: parse_spec_text(raw))
    except SpecError:
        pass


@BUDGETS
def test_fuzz_loader_random_bytes(examples):
    _fuzz(st.binary(max_size=300), _parse_bytes, examples)


@pytest.mark.parametrize(("text", "field", "line", "message"), [
    # PyYAML's reader errors span two lines ("...\n  in "<unicode string>", position 17")
    ("coordinates: [x]\n\x07: 1\n", "yaml", None, "unacceptable character #x0007"),
    ("coordinates: [x]\nforces: [\x1b]\n", "yaml", None, "unacceptable character #x001b"),
    # an empty key gave "<spec>:2: : ...", a key with a line break a line cut in two
    ('coordinates: [x]\n"": 1\n', "spec", 2, "keys must be non-empty names"),
    ('coordinates: [x]\n"0\\n": 1\n', "spec", 2, "keys must be non-empty names"),
    ('coordinates: [x]\nparameters: {"k\\tm": 1}\n', "parameters", 2,
     "keys must be non-empty names"),
], ids=["reader-bel", "reader-esc", "empty-key", "key-line-break", "key-control-char"])
def test_loader_errors_are_one_line(text: str, field: str, line: int | None, message: str):
    """Regression (found by the fuzzing): PyYAML reader errors, and keys
    that are empty or hold a line break, made error messages that were not one
    ``FILE:LINE: field: message`` line each."""
    with pytest.raises(SpecError) as info:
        load_spec_text(text)
    (problem,) = info.value.problems
    assert (problem.field, problem.line) == (field, line), problem
    assert message in problem.message
    assert len(str(info.value).splitlines()) == 1, str(info.value)


@pytest.mark.parametrize("runs", [pytest.param(ATHERIS_RUNS, id="default"),
                                  pytest.param(SLOW_ATHERIS_RUNS, id="slow",
                                               marks=pytest.mark.slow)])
def test_atheris_harness(runs: int):
    pytest.importorskip("atheris", reason="atheris is not installed (pip install atheris; "
                        "wheels exist for CPython 3.11 on x86-64 Linux)")
    harness = TESTS / "fuzz" / "fuzz_expressions.py"
    result = subprocess.run([sys.executable, str(harness), f"-atheris_runs={runs}", "-seed=9"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"Done {runs}" in result.stderr
