"""Initial data a user can trust: the open unknowns are solved with the given values held
fixed (from further starts when the guess fails), branches are named, and a given value is
moved only when no completion exists -- then as a structured warning with its size.

Every expectation is solved by hand here (circles, quartics), never by the code under test.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest

from cdyn.engine.errors import SpecError
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.completion import RANDOM_STARTS, random_starts
from cdyn.engine.numeric.initial import MOVED_GIVEN_VALUE, consistent_initial_state
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.spec.document import load_spec_text
from tests.helpers import cli, write_spec

#: The docs' pattern: x given, y left open, x_dot given. The default guess y = 0 is exactly
#: where d(phi)/dy = 2 y vanishes.
PENDULUM = """\
coordinates: [x, y]
parameters: {g: 1}
forces: ["0", "-g"]
constraints:
  holonomic: ["x**2 + y**2 - 1"]
initial:
  q: {x: 0.5}
  q_dot: {x: 0}
  EXTRA
simulate: {t_end: 0.5}
"""


def state_of(text: str):
    model = LambdifiedModel(ConstrainedSystem(load_spec_text(text)))
    return consistent_initial_state(model)


def pendulum(extra: str = "") -> str:
    return PENDULUM.replace("EXTRA", extra)


def test_open_unknown_is_solved_with_the_given_value_fixed():
    state = state_of(pendulum())
    assert state.q0[0] == 0.5  # the given value, bit for bit
    assert state.q0[1] == pytest.approx(math.sqrt(1 - 0.25), abs=1e-14)  # y = +sqrt(3)/2
    # phi_dot = 2 x x_dot + 2 y y_dot = 0 with x_dot = 0: y_dot = 0
    assert state.q_dot0 == pytest.approx([0.0, 0.0], abs=1e-14)
    assert state.moved == [] and state.warnings == []
    assert any("did not converge from the default guess y = 0" in n for n in state.notes)
    branches = [n for n in state.notes if "2 completions" in n]
    assert len(branches) == 1, state.notes
    # the other branch is named, with the guess that picks it
    assert "y = -0.8660254038" in branches[0]
    assert "initial.guess: {y: -0.866025}" in branches[0]


def test_initial_guess_picks_the_other_branch():
    state = state_of(pendulum("guess: {y: -0.866025}"))
    assert state.q0[0] == 0.5
    assert state.q0[1] == pytest.approx(-math.sqrt(0.75), abs=1e-14)
    assert any("from guess -0.866025" in s for s in state.solved)
    assert any("other(s): y = 0.8660254038" in n for n in state.notes)


def test_seeded_random_starts_complete_what_the_guess_and_the_lengths_miss():
    # F(y) = (y^2 - 1)^2 - 1/4 + x with x = 0 given: F' = 4 y (y^2 - 1) vanishes at the
    # guess 0 and at +-L = +-1 (L read from F: |F(1) - F(0)| = 1 >= |F(0)| = 3/4), so
    # Newton fails from all three; the roots are y^2 = 1 +- 1/2.
    text = """\
coordinates: [x, y]
constraints: {holonomic: ["(y**2 - 1)**2 - 1/4 + x"]}
initial: {q: {x: 0}}
"""
    first, second = state_of(text), state_of(text)
    y = first.q0[1]
    assert first.q0[0] == 0.0 and first.warnings == [] and first.moved == []
    assert min(abs(y**2 - 1.5), abs(y**2 - 0.5)) < 1e-12
    assert second.q0[1] == y  # seeded: the same completion on every run
    assert any("random start" in n for n in first.notes), first.notes


def test_random_starts_are_seeded_and_scaled():
    x0 = np.array([0.5, 0.0, 7.0])
    free = np.array([False, True, True])
    lengths = np.array([1.0, 3.0, 0.25])
    a = random_starts(x0, free, lengths)
    b = random_starts(x0, free, lengths)
    assert len(a) == RANDOM_STARTS
    for s, t in zip(a, b, strict=True):
        np.testing.assert_array_equal(s.x, t.x)
        assert s.x[0] == 0.5  # a given value never moves
        assert abs(s.x[1]) <= 2 * 3.0 and abs(s.x[2]) <= 2 * 0.25


def test_no_completion_with_the_given_values_projects_with_a_warning():
    # x = 2 leaves no real y on the unit circle: the nearest point of the circle to (2, 0)
    # (y = 0 is where |phi| is least with x fixed) is (1, 0), a move of x by 1.
    state = state_of(PENDULUM.replace("{x: 0.5}", "{x: 2}").replace("EXTRA", ""))
    assert state.q0 == pytest.approx([1.0, 0.0], abs=1e-9)
    (warning,) = state.warnings
    assert warning.kind == MOVED_GIVEN_VALUE and warning.field == "initial.q.x"
    assert warning.given == 2.0 and warning.used == pytest.approx(1.0, abs=1e-9)
    assert warning.size == pytest.approx(1.0, abs=1e-9)
    assert "moved" in warning.message and "consistency: check" in warning.message


def test_check_refuses_when_no_completion_exists():
    text = PENDULUM.replace("{x: 0.5}", "{x: 2}").replace("EXTRA", "consistency: check")
    with pytest.raises(SpecError) as info:
        state_of(text)
    message = str(info.value)
    assert "initial" in message and "no completion with the given values held fixed" in message
    assert "consistency: check moves no given value" in message


def test_cli_summaries_json_and_result_file_carry_the_warning(tmp_path):
    # All given, inconsistent: (0.5, 0.5) projects to (1/sqrt 2, 1/sqrt 2) (identity M).
    path = write_spec(tmp_path, PENDULUM.replace("{x: 0.5}", "{x: 0.5, y: 0.5}")
                      .replace("EXTRA", ""))
    out = tmp_path / "r.h5"
    checked = cli("check", path)
    assert checked.exit_code == 0, checked.output
    assert "warning       initial.q.x: the given value 0.5 was moved to 0.7071067812" \
        in checked.stdout
    result = cli("run", path, "-o", out, "--json", "--backend", "python")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    moved = [w for w in summary["warnings"] if w["kind"] == MOVED_GIVEN_VALUE]
    assert [w["field"] for w in moved] == ["initial.q.x", "initial.q.y"]
    for w in moved:
        assert w["size"] == pytest.approx(1 / math.sqrt(2) - 0.5, abs=1e-12)
    with h5py.File(out, "r") as f:
        stored = json.loads(f.attrs["warnings"])
    assert [w["field"] for w in stored if w["kind"] == MOVED_GIVEN_VALUE] == \
        ["initial.q.x", "initial.q.y"]
    text = cli("run", path, "-o", out, "--backend", "python").stdout
    assert "  warning      initial.q.y: the given value 0.5 was moved" in text


def test_defaulted_mass_is_said_in_check_and_run(tmp_path):
    # m = 3 and forces -m g with no `mass:`: the mass is the identity, the fall is at 3 g.
    text = """\
coordinates: [y]
parameters: {m: 3, g: 9.81}
forces: ["-m*g"]
initial: {q: {y: 0}, q_dot: {y: 0}}
simulate: {t_end: 0.1}
"""
    path = write_spec(tmp_path, text)
    checked = cli("check", path)
    assert checked.exit_code == 0, checked.output
    assert "identity (the default: the spec gives no `mass`" in checked.stdout
    out = tmp_path / "r.h5"
    result = cli("run", path, "-o", out, "--json", "--backend", "python")
    assert json.loads(result.stdout)["mass"] == {"kind": "identity", "defaulted": True}
    with h5py.File(out, "r") as f:
        assert json.loads(f.attrs["mass"])["defaulted"] is True
        # y = -(m g) t^2 / 2 with M = 1: the defaulted mass really is the identity
        t, y = f["t"][()], f["q"][:, 0]
    np.testing.assert_allclose(y, -3 * 9.81 * t**2 / 2, atol=1e-9)
    given = write_spec(tmp_path, text.replace("forces:", "mass: [m]\nforces:"), "m.yaml")
    result = cli("run", given, "-o", out, "--json", "--backend", "python")
    assert json.loads(result.stdout)["mass"] == {"kind": "diagonal", "defaulted": False}


def test_unused_declared_names_are_warned(tmp_path):
    text = """\
coordinates: [x]
parameters: {k: 2, unused: 5, c: 1}
definitions: {spare: x**2, used: k*x}
forces: ["-used"]
initial: {q: {x: c}}
"""
    result = cli("check", write_spec(tmp_path, text))
    assert result.exit_code == 0, result.output
    warned = [ln for ln in result.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warned) == 2, result.stderr
    assert ":2: parameters.unused: the parameter 'unused' is declared but no expression " \
        "uses it" in warned[0]
    assert ":3: definitions.spare: the definition 'spare'" in warned[1]
    assert "  warning       " in result.stdout  # and in the check summary
