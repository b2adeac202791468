"""Velocity terms that are not defined, or not differentiable, at rest (q_dot = 0, where
every equilibrium lies): a `dissipation` of 1/x_dot or sqrt(x_dot) is accepted by the
spec (with a warning) but its force is infinite at rest; one of |x_dot|^(3/2) has a force
finite at rest whose derivative is infinite there (no linearisation)."""

from __future__ import annotations

import pytest

from cdyn.engine.analysis.classify import analyze
from cdyn.engine.errors import EXIT_BAD_INPUT, SpecError
from cdyn.engine.spec.document import load_spec_text
from tests.helpers import cdyn_process

SPEC = """
cdyn: 1
name: drag
coordinates: [x]
potential: "x**2/2"
dissipation: "{D}"
initial:
  q: {{x: 0.1}}
  q_dot: {{x: 0}}
simulate: {{t_end: 1}}
"""


@pytest.mark.parametrize("D", ["1/x_dot", "sqrt(x_dot)"])
def test_a_force_infinite_at_rest_is_a_spec_error_naming_the_field(D, tmp_path):
    # D = 1/x_dot: -dD/dx_dot = 1/x_dot**2; D = sqrt(x_dot): -1/(2 sqrt(x_dot)); both are
    # infinite at x_dot = 0, so no state at rest has a defined acceleration
    spec = load_spec_text(SPEC.format(D=D))
    with pytest.raises(SpecError) as caught:
        analyze(spec)
    message = str(caught.value)
    assert "dissipation" in message and "at rest" in message
    path = tmp_path / "drag.yaml"
    path.write_text(SPEC.format(D=D))
    result = cdyn_process("equilibria", path)
    assert result.returncode == EXIT_BAD_INPUT, result.stdout + result.stderr
    assert "internal error" not in result.stderr
    assert "dissipation" in result.stderr


def test_a_force_not_differentiable_at_rest_is_inconclusive_with_the_reason():
    # D = |x_dot|^(3/2): the force -(3/2) sign(x_dot) |x_dot|^(1/2) vanishes at rest, so
    # x = 0 is an equilibrium, but its derivative ~ |x_dot|^(-1/2) is infinite there:
    # Eq. (125) does not exist and nothing may be decided from it
    doc, _ = analyze(load_spec_text(SPEC.format(D="(x_dot**2)**(3/4)")))
    (s,) = doc["sets"]
    assert s["point"] == {"x": 0.0}
    assert s["main_result"] == "inconclusive"
    assert "no linearisation" in s["reason"] and "dissipation" in s["reason"]
