"""Initial values put into a spec (spec/initial_values.with_initial): what a sweep's
``--initial`` and ``--verify`` both use. Expected values are the doubles given (exact
rationals round-trip through float) and the spec's own values plus the offsets."""

from __future__ import annotations

import pytest
import sympy as sp

from cdyn.engine.errors import UsageError
from cdyn.engine.spec.document import load_spec
from cdyn.engine.spec.initial_values import with_initial
from tests.helpers import PAPER_SPECS

EX03 = PAPER_SPECS / "ex03_power_constraint_even.yaml"  # initial: x2 = 0.5, x2_dot = 0.5


def test_replace_and_offset_keep_the_doubles():
    spec = load_spec(EX03)
    out = with_initial(spec, {"q.x1": (0.1, False), "q_dot.x2_dot": (0.25, True),
                              "q.x2": (1e-3, True)})
    assert float(out.initial.q["x1"]) == 0.1
    assert float(out.initial.q["x2"]) == 0.5 + 1e-3
    assert float(out.initial.q_dot["x2_dot"]) == 0.75
    assert isinstance(out.initial.q["x1"], sp.Rational)
    assert out.initial.guess == spec.initial.guess and spec.initial.q.get("x1") is None


def test_project_drops_the_guess():
    spec = load_spec(EX03)
    out = with_initial(spec, {"q.x1": (0.0, False)}, project=True)
    assert out.initial.consistency == "project" and out.initial.guess == {}


@pytest.mark.parametrize("name, words", [("q.y", "no coordinate 'y'"),
                                         ("x.x1", "no coordinate"),
                                         ("q_dot.x1", "no initial.q_dot value for x1")])
def test_bad_names_and_offsets_are_usage_errors(name, words):
    with pytest.raises(UsageError, match=words):
        with_initial(load_spec(EX03), {name: (1.0, True)})
