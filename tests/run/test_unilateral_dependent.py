"""Dependent (redundant) and simultaneous unilateral rows, on both backends, against
closed forms written here (every mass 1, forces linear in t, everything starts at rest on
its floor with restitution 0):

- a ball y with the two rows y >= 0 and 2 y >= 0 (the same floor twice: a dependent
  active set) under the force -g + 20 t lifts off when the force turns positive,
  t = g / 20, and then y = (20/6) (t - t_l)^3 (y_ddot = 20 (t - t_l));
- two independent masses on two floors under the same force -g + 20 t both lift off at
  t = g / 20 (two releases at one instant: each row's force is zero there);
- x and y linked by the holonomic row x - y = 0, each on its floor (x >= 0, y >= 0: the
  second row is implied by the first and the link), under -g + 20 t on x and -g + 10 t
  on y: the rigid pair lifts off when its total force turns positive, -2 g + 30 t = 0,
  with a bounded number of events (the run must not stall in repeated impacts).
"""

from __future__ import annotations

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec
from tests.helpers import write_spec

G = 9.81
#: The event-time tolerance (a root located on the dense output at the default rtol).
T_TOL = 1e-7

BACKENDS = ["python", pytest.param("compiled", marks=pytest.mark.skipif(
    compiler() is None, reason="no C compiler"))]

HEAD = """\
cdyn: 1
name: {name}
parameters: {{g: 9.81}}
"""

REDUNDANT = HEAD.format(name="redundant_floor") + """\
coordinates: [y]
forces: {y: -g + 20*t}
constraints:
  unilateral:
    - {gap: y, restitution: 0, name: floor}
    - {gap: 2*y, restitution: 0, name: floor_twice}
initial: {q: {y: 0}, q_dot: {y: 0}}
simulate: {t_end: 1, max_steps: 5000}
output: {samples: 11}
"""

TWO_FLOORS = HEAD.format(name="two_floors") + """\
coordinates: [x, y]
forces: {x: -g + 20*t, y: -g + 20*t}
constraints:
  unilateral:
    - {gap: x, restitution: 0, name: floor1}
    - {gap: y, restitution: 0, name: floor2}
initial: {q: {x: 0, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 1, max_steps: 5000}
output: {samples: 11}
"""

LINKED = HEAD.format(name="linked_pair") + """\
coordinates: [x, y]
forces: {x: -g + 20*t, y: -g + 10*t}
constraints:
  holonomic: [x - y]
  unilateral:
    - {gap: x, restitution: 0, name: floor1}
    - {gap: y, restitution: 0, name: floor2}
initial: {q: {x: 0, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 1, max_steps: 5000}
output: {samples: 11}
"""

#: More events than this means the run toggled (each row: a contact and a release).
MAX_EVENTS = 8


def _run(tmp_path, text, backend):
    sim = simulate(load_spec(write_spec(tmp_path, text)), RunRequest(backend=backend))
    assert sim.solver_info["backend"] == backend
    assert sim.traj.status == "ok", sim.traj.message
    assert len(sim.traj.events) <= MAX_EVENTS
    return sim


def _releases(sim) -> dict[str, float]:
    return {r.name: r.t for r in sim.traj.events if r.kind == "release"}


def _lifted(t: float, t_l: float, rate: float) -> float:
    """The height at t of a unit mass at rest from t_l under a force rate (t - t_l)."""
    return rate / 6 * max(t - t_l, 0.0) ** 3


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_ball_on_a_redundant_floor_lifts_off_when_its_force_turns_positive(
        tmp_path, backend):
    sim = _run(tmp_path, REDUNDANT, backend)
    t_l = G / 20
    releases = _releases(sim)
    assert set(releases) == {"floor", "floor_twice"}
    assert all(abs(t - t_l) < T_TOL for t in releases.values())
    y = np.asarray(sim.traj.q)[:, 0]
    t = np.asarray(sim.traj.t)
    expected = np.array([_lifted(s, t_l, 20.0) for s in t])
    assert np.allclose(y, expected, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_masses_lifted_at_the_same_instant_are_both_released(tmp_path, backend):
    sim = _run(tmp_path, TWO_FLOORS, backend)
    t_l = G / 20
    releases = _releases(sim)
    assert set(releases) == {"floor1", "floor2"}
    assert all(abs(t - t_l) < T_TOL for t in releases.values())
    q = np.asarray(sim.traj.q)
    expected = _lifted(1.0, t_l, 20.0)
    assert np.allclose(q[-1], [expected, expected], rtol=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_linked_pair_on_two_floors_lifts_off_when_its_total_force_turns_positive(
        tmp_path, backend):
    sim = _run(tmp_path, LINKED, backend)
    t_l = 2 * G / 30
    releases = _releases(sim)
    assert releases, "the pair never lifted off"
    assert all(abs(t - t_l) < T_TOL for t in releases.values())
    assert not any(r.kind == "impact" for r in sim.traj.events)
    q = np.asarray(sim.traj.q)
    # the pair's acceleration is half its total force: (30 (t - t_l)) / 2
    expected = _lifted(1.0, t_l, 15.0)
    assert np.allclose(q[-1], [expected, expected], rtol=1e-6)
