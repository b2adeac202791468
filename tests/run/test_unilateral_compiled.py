"""Unilateral rows on the compiled backend (C integrates each smooth phase on the library
of its active set and locates the transitions on its dense output; Python applies them),
against closed forms written here and against the Python backend:

- the bouncing ball (h, e) dropped from rest: impact k at t1 (1 + 2e + ... + 2e^(k-1)),
  t1 = sqrt(2h/g), and the Zeno rest time t1 (1 + e)/(1 - e);
- the particle leaving the top of a circle of radius R with speed v0 at
  cos(theta) = 2/3 + v0^2/(3gR) (a release: the contact force reaches zero);
- every spec of specs/contact: the same events (kinds, rows) at the same times on both
  backends, to the runs' tolerance;
- a Zeno sequence that crosses a checkpoint, resumed from the checkpoint file by a fresh
  run (a new Contacts, as in a new process): the same rest time as the uninterrupted run;
- a streamed run writes the rows' datasets as an in-memory one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import cdyn
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run import stream
from cdyn.engine.run.checkpoint import Checkpoint
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec
from tests.helpers import cli_code_out, write_spec

CONTACT = Path(__file__).resolve().parents[2] / "specs" / "contact"
G = 9.81
#: specs/contact/bouncing_ball.yaml's h and e.
H, E = 1.0, 0.5

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def _run(path, **request):
    return simulate(load_spec(path), RunRequest(**request))


def _rest_time(h: float, e: float) -> float:
    return math.sqrt(2 * h / G) * (1 + e) / (1 - e)


@pytest.mark.parametrize("method", ["DOP853", "RK45", "Radau"])
def test_the_ball_on_the_compiled_backend_impacts_and_rests_at_the_closed_form_times(method):
    sim = _run(CONTACT / "bouncing_ball.yaml", method=method, backend="compiled",
               rtol=1e-12, atol=1e-12)
    assert sim.solver_info["backend"] == "compiled"
    events = sim.traj.events
    impacts = [r for r in events if r.kind == "impact"]
    t1 = math.sqrt(2 * H / G)
    for k, r in enumerate(impacts[:8]):
        assert abs(r.t - t1 * (1 + 2 * sum(E ** j for j in range(1, k + 1)))) < 1e-9
    assert [r.kind for r in events][-1] == "contact"
    assert abs(events[-1].t - _rest_time(H, E)) < 1e-6
    t = np.asarray(sim.traj.t)
    resting = t > _rest_time(H, E) + 1e-3
    assert np.all(sim.data["unilateral_active"][resting] == 1)
    assert np.allclose(sim.data["unilateral_force"][resting], G, rtol=1e-9)


@pytest.mark.parametrize("method", ["DOP853", "Radau"])
def test_the_particle_leaves_the_circle_at_the_closed_form_angle_on_the_compiled_backend(
        method):
    R, v0 = 1.0, 0.5  # specs/contact/sphere_slide.yaml
    sim = _run(CONTACT / "sphere_slide.yaml", method=method, backend="compiled")
    assert sim.solver_info["backend"] == "compiled"
    assert [r.kind for r in sim.traj.events] == ["contact", "release"]
    release = sim.traj.events[1]
    assert abs(release.q[1] / R - (2 / 3 + v0 ** 2 / (3 * G * R))) < 1e-8


@pytest.mark.parametrize("name", ["bouncing_ball", "sphere_slide", "string_pendulum",
                                  "chain_drop"])
def test_both_backends_find_the_same_events_at_the_same_times(name):
    spec = CONTACT / f"{name}.yaml"
    a = cdyn.run(spec, output=False, backend="python")
    b = cdyn.run(spec, output=False, backend="compiled")
    assert b.solver["backend"] == "compiled"
    assert list(a.events.kind) == list(b.events.kind)
    assert list(a.events.name) == list(b.events.name)
    # the Zeno contact is extrapolated from impacts located to the tolerance; the others
    # are located to a few ulps of the same dense output's accuracy
    assert np.max(np.abs(a.events.t - b.events.t)) < 1e-8
    assert np.max(np.abs(a.q - b.q)) < 1e-7


def test_the_chain_drop_on_the_compiled_backend_stays_above_the_floor():
    sim = _run(CONTACT / "chain_drop.yaml", backend="compiled")
    assert sim.solver_info["backend"] == "compiled" and sim.traj.status == "ok"
    gap = sim.data["unilateral_gap"]
    assert gap.min() > -1e-9  # no penetration beyond the tolerance
    assert np.all(sim.data["unilateral_active"][-1] == 1)  # every mass rests on the floor
    assert np.max(np.abs(gap[-1])) < 1e-9
    for _, delta_T, lam in sim.traj.impacts:
        assert delta_T <= 1e-12 and np.all(lam >= 0)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_zeno_sequence_resumed_from_a_checkpoint_rests_at_the_same_time(tmp_path,
                                                                         backend):
    # at rtol = atol = 1e-3 the ball bounces five times (0.45, 0.90, 1.13, 1.24, 1.30)
    # before its rebound is below the tolerance: the checkpoint at 1.2 leaves two of
    # them to the resumed run, too few for the ratio test without the three before
    path = tmp_path / "ball.checkpoint.h5"
    request = RunRequest(t_end=1.5, rtol=1e-3, atol=1e-3, backend=backend)
    whole = simulate(load_spec(CONTACT / "bouncing_ball.yaml"), request,
                     checkpoint=Checkpoint(0.6, path))
    assert path.exists()  # the last checkpoint, at t = 1.2
    resumed = simulate(load_spec(CONTACT / "bouncing_ball.yaml"), request,
                       checkpoint=Checkpoint(0.6, path, resume=True))
    assert resumed.solver_info["backend"] == backend
    for sim in (whole, resumed):
        kinds = [r.kind for r in sim.traj.events]
        assert kinds == ["impact"] * 5 + ["contact"]
        assert abs(sim.traj.events[-1].t - _rest_time(H, E)) < 1e-6
    # the impacts after the boundary are replayed identically
    assert resumed.traj.events[-1].t == whole.traj.events[-1].t
    assert np.array_equal(np.asarray(resumed.traj.q), np.asarray(whole.traj.q))
    assert np.array_equal(resumed.data["unilateral_active"], whole.data["unilateral_active"])


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_streamed_run_writes_the_rows_datasets_as_an_in_memory_run(monkeypatch, backend):
    def datasets(streamed):
        sim = simulate(load_spec(CONTACT / "bouncing_ball.yaml"), RunRequest(backend=backend),
                       stream=streamed)
        out = {}
        for key in ("unilateral_gap", "unilateral_active", "unilateral_force"):
            value = sim.data[key]
            out[key] = value.read(0, len(value)) if streamed else np.asarray(value)
        sim.close()
        return out

    in_memory = datasets(False)
    monkeypatch.setattr(stream, "STREAM_MIN_SAMPLES", 10)  # these 401 samples stream
    streamed = datasets(True)
    assert in_memory["unilateral_active"].sum() > 100  # it rests from t = 1.35 to 2
    for key, value in in_memory.items():
        assert np.array_equal(np.asarray(streamed[key]).reshape(value.shape), value), key


def test_a_sweep_runs_each_restitution_on_the_compiled_backend(tmp_path):
    result = cdyn.sweep(CONTACT / "bouncing_ball.yaml", grid={"e": [0.3, 0.5]},
                        output=tmp_path / "sweep", workers=1)
    for row in result.rows:
        assert row["backend"] == "compiled" and row["events"]["contact"] == 1
        events = cdyn.open_result(tmp_path / "sweep" / row["file"]).events
        assert abs(events.t[-1] - _rest_time(H, row["inputs"]["e"])) < 1e-6


def test_a_second_run_of_the_same_spec_keeps_its_unilateral_rows(tmp_path):
    # a compiled run leaves a manifest for warm runs, which read no sympy: the rows'
    # gaps and active sets' libraries come from the spec's expressions, so a spec with
    # unilateral rows must never run warm (a warm run would drop its rows)
    for k in range(2):
        code, text = cli_code_out("run", CONTACT / "bouncing_ball.yaml", "-o",
                                  tmp_path / f"b{k}.h5", "--json")
        assert code == 0
        summary = json.loads(text)
        assert summary["solver"]["backend"] == "compiled"
        assert summary["events"]["by_kind"]["contact"] == 1
        assert abs(summary["events"]["last"]["t"] - _rest_time(H, E)) < 1e-6


def test_the_specs_events_beside_the_rows_match_on_both_backends(tmp_path):
    # apexes (record) between the impacts, and a stop event at t = 1.2 that ends the run
    # between two impacts: the same events, at the same times, on both backends
    text = (CONTACT / "bouncing_ball.yaml").read_text() + (
        "events:\n  - {name: apex, when: y_dot, direction: falling}\n"
        "  - {name: end, when: t - 1.2, direction: rising, action: stop}\n")
    path = write_spec(tmp_path, text)
    a = cdyn.run(path, output=False, backend="python")
    b = cdyn.run(path, output=False, backend="compiled")
    assert b.solver["backend"] == "compiled"
    for r in (a, b):
        assert list(r.events.kind) == ["impact", "record", "impact", "record", "impact",
                                       "record", "stop"]
        assert r.message == "stopped by event 'end' at t=1.2" and r.t[-1] == 1.2
    assert np.max(np.abs(a.events.t - b.events.t)) < 1e-12
    t1 = math.sqrt(2 * H / G)  # the first apex: h e^2 at t1 (1 + e)
    assert abs(b.events.t[1] - t1 * (1 + E)) < 1e-9 and abs(b.events.q[1, 0] - H * E ** 2) < 1e-9


@pytest.mark.slow
def test_a_chain_of_six_lands_with_the_same_contacts_on_both_backends():
    # simultaneous and redundant contacts: many active sets, each its own library
    a = cdyn.run(CONTACT / "chain_drop.yaml", output=False, backend="python",
                 overrides={"N": 6})
    b = cdyn.run(CONTACT / "chain_drop.yaml", output=False, backend="compiled",
                 overrides={"N": 6})
    assert b.solver["backend"] == "compiled" and b.status == "ok"
    assert list(a.events.kind) == list(b.events.kind)
    assert list(a.events.name) == list(b.events.name)
    assert np.max(np.abs(a.events.t - b.events.t)) < 1e-9  # rtol 1e-10
    assert b.extras["unilateral_gap"].min() > -1e-9
    assert np.all(b.extras["unilateral_active"][-1] == 1)
