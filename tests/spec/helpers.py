"""Helpers of the spec tests: load a spec text and read back its problem lines; parse one
expression with the test symbols.

Problems are reported as ``FILE:LINE: field: message``; :func:`find` and :func:`only` pick
the line a test expects.
"""

from __future__ import annotations

import re
import textwrap

import pytest
import sympy as sp

from cdyn.engine.errors import SpecError
from cdyn.engine.spec.document import load_spec_text
from cdyn.engine.spec.expressions import parse_expression

SOURCE = "s.yaml"
MIB = 1 << 20
#: "Well under a second" for every refused resource bomb.
FAST = 0.5

x, y, z = sp.symbols("x y z", real=True)
x_dot, y_dot = sp.symbols("x_dot y_dot", real=True)
t = sp.Symbol("t", real=True)
#: The names an expression under test may use.
NAMES = {"x": x, "y": y, "z": z, "t": t}


def parse(text: str, names: dict | None = None) -> sp.Expr:
    """``text`` through the safe parser with :data:`NAMES` (or ``names``)."""
    return parse_expression(text, NAMES if names is None else names)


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

