"""The spec's `events`: zero crossings located on the dense output, recorded or stopping
the run, in the result file, the summaries and the Python API.

Every expected time is a closed form written here: free fall y = h - g t^2/2 (plus a
throw upwards), the pendulum's period 4 K(k)/omega0 with k = sin(theta0/2), the zeros of
a harmonic oscillator's cos(omega t) and of a quadratic in a uniform motion's x = v t.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from scipy.special import ellipk

import cdyn
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import cli_code_out, cli_ok, read_result, write_spec

G, H, LANDING = 9.81, 1.0, 0.2
FREE_FALL = f"""
cdyn: 1
name: free_fall
coordinates: [y]
parameters: {{g: {G}, h: {H}}}
forces: ["-g"]
initial: {{q: {{y: h}}, q_dot: {{y: 0}}}}
simulate: {{t_end: 2, rtol: 1e-10, atol: 1e-12}}
output: {{samples: 201}}
events:
  - {{name: landed, when: "y - {LANDING}", direction: falling, action: stop}}
"""

THETA0, OMEGA0 = 1.0, math.sqrt(G)  # unit length: omega0^2 = g / L
#: The pendulum in Cartesian coordinates on x^2 + y^2 = 1, released at rest at theta0 from
#: the downward vertical: x_dot = cos(theta) theta_dot falls through zero at the right
#: turning point, once per period (at t = T, 2T, ...; not at the release, where it is 0).
PENDULUM = f"""
cdyn: 1
name: pendulum_events
coordinates: [x, y]
parameters: {{g: {G}}}
potential: g*y
constraints: {{holonomic: ["x**2 + y**2 - 1"]}}
initial: {{q: {{x: {math.sin(THETA0)!r}, y: {-math.cos(THETA0)!r}}}, q_dot: {{x: 0, y: 0}}}}
simulate: {{t_end: 7, rtol: 1e-11, atol: 1e-12}}
output: {{samples: 11}}
events:
  - {{name: right_turn, when: x_dot, direction: falling}}
"""

OMEGA = 2.0
#: x = cos(2 t): zeros at (k + 1/2) pi / 2, falling for even k, rising for odd k.
OSCILLATOR = f"""
cdyn: 1
name: oscillator_events
coordinates: [x]
parameters: {{w: {OMEGA}}}
forces: ["-w**2*x"]
initial: {{q: {{x: 1}}, q_dot: {{x: 0}}}}
simulate: {{t_end: 5, rtol: 1e-11, atol: 1e-12}}
output: {{samples: 51}}
events:
  - {{name: up, when: x, direction: rising}}
  - {{name: down, when: x, direction: falling}}
  - {{name: any, when: x}}
"""

V = 1.0
#: A uniform motion x = v t has no error to control: the steps grow tenfold each time and
#: the last ones span both zeros of (x - 0.3)(x - 0.6).
UNIFORM = f"""
cdyn: 1
name: uniform_events
coordinates: [x]
parameters: {{v: {V}}}
forces: ["0"]
initial: {{q: {{x: 0}}, q_dot: {{x: v}}}}
simulate: {{t_end: 1, rtol: 1e-6, atol: 1e-9, method: DOP853}}
output: {{samples: 3}}
events:
  - {{name: quadratic, when: "(x - 0.3)*(x - 0.6)"}}
"""


def test_a_stop_event_ends_the_run_at_the_closed_form_time(tmp_path):
    out = tmp_path / "fall.h5"
    code, text = cli_code_out("run", write_spec(tmp_path, FREE_FALL), "-o", out, "--json")
    assert code == 0
    summary = json.loads(text)
    t_land = math.sqrt(2 * (H - LANDING) / G)
    assert summary["status"] == "ok"
    head = "stopped by event 'landed' at t="
    assert summary["message"].startswith(head)
    assert abs(float(summary["message"][len(head):]) - t_land) < 1e-8
    assert summary["events"]["count"] == 1
    assert summary["events"]["by_kind"] == {"record": 0, "stop": 1}
    data = read_result(out)
    with h5py.File(out, "r") as f:
        t_event = f["events/t"][()]
        assert [s.decode() for s in f["events/kind"][()]] == ["stop"]
        assert [s.decode() for s in f["events/name"][()]] == ["landed"]
        q, q_dot = f["events/q"][()], f["events/q_dot"][()]
    assert t_event.shape == (1,) and q.shape == (1, 1) and q_dot.shape == (1, 1)
    assert abs(t_event[0] - t_land) < 1e-8
    assert abs(q[0, 0] - LANDING) < 1e-8 and abs(q_dot[0, 0] + G * t_land) < 1e-8
    # the samples stop at the event: the last one is the last grid time before it
    grid = np.linspace(0, 2, 201)
    assert np.array_equal(data["t"], grid[grid <= t_event[0]])


def test_the_pendulum_period_from_record_events(tmp_path):
    result = cdyn.run(write_spec(tmp_path, PENDULUM), output=False, backend="python")
    period = 4 * ellipk(math.sin(THETA0 / 2) ** 2) / OMEGA0
    events = result.events
    assert result.status == "ok" and result.message == "integration reached t_end"
    count = int(7 // period)
    assert len(events) == count >= 2
    assert set(events.kind) == {"record"} and set(events.name) == {"right_turn"}
    assert np.max(np.abs(events.t - period * np.arange(1, count + 1))) < 1e-8
    # at the right turning point: at rest at theta0 again
    assert np.max(np.abs(events.q - [math.sin(THETA0), -math.cos(THETA0)])) < 1e-8
    assert np.max(np.abs(events.q_dot)) < 1e-8


def test_direction_filters_the_crossings(tmp_path):
    result = cdyn.run(write_spec(tmp_path, OSCILLATOR), output=tmp_path / "osc.h5")
    zeros = (np.arange(3) + 0.5) * math.pi / OMEGA  # the zeros of cos(2 t) below t_end = 5
    expected = {"down": zeros[0::2], "up": zeros[1::2], "any": zeros}
    for source in (result, cdyn.open_result(tmp_path / "osc.h5")):
        events = source.events
        names = np.array(events.name)
        for name, times in expected.items():
            assert np.sum(names == name) == len(times)
            assert np.max(np.abs(events.t[names == name] - times)) < 1e-8
        assert np.all(np.diff(events.t) >= 0)  # in time order
    assert result.summary["events"]["count"] == 6
    assert result.summary["events"]["by_kind"] == {"record": 6, "stop": 0}


def test_two_crossings_in_one_step_are_both_found_in_order(tmp_path):
    sim = simulate(load_spec(write_spec(tmp_path, UNIFORM)))
    events = sim.traj.events
    assert [e.t for e in events] == pytest.approx([0.3 / V, 0.6 / V], abs=1e-12)
    # falling through zero first, then rising: the function's sign at the states
    assert [float(e.q[0]) for e in events] == pytest.approx([0.3, 0.6], abs=1e-12)
    # and both inside one accepted step (t - h, t]: found by the probes inside it
    (step,) = [(t - h, t) for t, h in sim.traj.steps if t - h < events[0].t <= t]
    assert step[0] < events[1].t <= step[1]


def test_events_do_not_change_the_steps_or_the_samples(tmp_path):
    """Events are found on the interpolant, never by stepping onto them: a run with
    record events has the same steps and bit-identical samples as one without."""
    on_python = RunRequest(backend="python")  # where a spec with events runs
    with_events = simulate(load_spec_text(OSCILLATOR), on_python)
    without = simulate(load_spec_text(OSCILLATOR.split("events:")[0]), on_python)
    assert len(with_events.traj.events) == 6 and not without.traj.events
    assert with_events.traj.steps == without.traj.steps
    assert np.array_equal(with_events.data["q"], without.data["q"])
    assert np.array_equal(with_events.data["t"], without.data["t"])


def test_a_spec_without_events_has_no_group_and_no_summary_key(tmp_path):
    out = tmp_path / "plain.h5"
    text = cli_ok("run", write_spec(tmp_path, OSCILLATOR.split("events:")[0]), "-o", out,
                  "--json")
    assert "events" not in json.loads(text)
    with h5py.File(out, "r") as f:
        assert "events" not in f
    assert cdyn.open_result(out).events is None


def test_an_event_that_never_happens_leaves_an_empty_group(tmp_path):
    out = tmp_path / "never.h5"
    spec = OSCILLATOR.split("events:")[0] + 'events:\n  - {when: "x - 2"}\n'
    text = cli_ok("run", write_spec(tmp_path, spec), "-o", out)
    assert "events       0 (record 0, stop 0)" in text
    with h5py.File(out, "r") as f:
        g = f["events"]
        assert g["t"].shape == (0,) and g["name"].shape == (0,) and g["kind"].shape == (0,)
        assert g["q"].shape == (0, 1) and g["q_dot"].shape == (0, 1)


def test_the_text_summary_names_the_first_and_last_event(tmp_path):
    text = cli_ok("run", write_spec(tmp_path, OSCILLATOR), "-o", tmp_path / "o.h5")
    line = next(s for s in text.splitlines() if s.strip().startswith("events"))
    zeros = (np.arange(3) + 0.5) * math.pi / OMEGA
    assert "6 (record 6, stop 0)" in line
    assert f"first 'down' at t={zeros[0]:.6f}"[:-3] in line
    assert "last 'any' (record)" in line


def test_a_spec_with_events_runs_on_the_compiled_backend(tmp_path):
    """The compiled backend locates the events itself (no fallback to Python): its run
    stops at the same closed-form time."""
    path = write_spec(tmp_path, FREE_FALL)
    summary = json.loads(cli_ok("run", path, "-o", tmp_path / "c.h5", "--backend",
                                "compiled", "--json"))
    assert summary["solver"]["backend"] == "compiled"
    head = "stopped by event 'landed' at t="
    assert summary["status"] == "ok" and summary["message"].startswith(head)
    assert abs(float(summary["message"][len(head):])
               - math.sqrt(2 * (H - LANDING) / G)) < 1e-8


def test_events_are_kept_across_checkpoint_segments(tmp_path):
    out = tmp_path / "ckpt.h5"
    cli_ok("run", write_spec(tmp_path, OSCILLATOR), "-o", out, "--checkpoint-every", "1")
    result = cdyn.open_result(out)
    zeros = (np.arange(3) + 0.5) * math.pi / OMEGA  # in segments [0,1), [2,3) and [3,4)
    names = np.array(result.events.name)
    assert np.max(np.abs(result.events.t[names == "any"] - zeros)) < 1e-8
    assert len(result.events) == 6


def test_a_stop_event_in_a_later_checkpoint_segment_ends_the_run(tmp_path):
    out = tmp_path / "fall_ckpt.h5"
    cli_ok("run", write_spec(tmp_path, FREE_FALL), "-o", out, "--checkpoint-every", "0.1")
    result = cdyn.open_result(out)
    assert result.status == "ok" and result.message.startswith("stopped by event 'landed'")
    assert abs(result.events.t[0] - math.sqrt(2 * (H - LANDING) / G)) < 1e-8
    assert not (tmp_path / "fall_ckpt.checkpoint.h5").exists()


BASE = """\
cdyn: 1
coordinates: [y]
parameters: {g: 9.81}
forces: ["-g"]
initial: {q: {y: 1}, q_dot: {y: 0}}
events:
"""


@pytest.mark.parametrize(("entry", "message"), [
    ("- {when: y, direction: up}",
     "events[0].direction: unknown direction 'up'; expected one of: rising, falling, both"),
    ("- {when: y, action: halt}",
     "events[0].action: unknown action 'halt'; expected one of: record, stop"),
    ("- {when: y, directon: rising}",
     "events[0].directon: unknown key 'directon'; did you mean 'direction'?"),
    ("- {when: 2*g}", "events[0].when: '2*g' is constant"),
    ("- {when: 0.5}", "events[0].when: '0.5' is constant"),
    ("- {when: yy}", "events[0].when: undeclared name 'yy'; did you mean 'y'?"),
    ("- {name: a, when: y}\n  - {name: a, when: y_dot}",
     "events[1].name: duplicate event name 'a' (also events[0])"),
    ("- {direction: rising}", "events[0]: missing key 'when'"),
    ("- {when: y, name: 'two words'}", "events[0].name: 'two words' is not an event name"),
    ("{when: y}", "events: must be a list of events"),
])
def test_bad_events_are_refused_with_their_line(tmp_path, entry, message):
    path = write_spec(tmp_path, BASE + "  " + entry + "\n")
    code, text = cli_code_out("check", path)
    assert code == 2
    line = 8 if "events[1]" in message else 7  # BASE's `events:` is line 6
    assert f"{path}:{line}: {message}" in text


def test_the_default_name_direction_and_action(tmp_path):
    spec = load_spec(write_spec(tmp_path, BASE + "  - {when: y}\n  - {name: b, when: y_dot}\n"))
    first, second = spec.events
    assert (first.name, first.direction, first.action) == ("events[0]", "both", "record")
    assert second.name == "b" and first.line == 7


def test_a_checkpoint_keeps_the_events_for_resume(tmp_path):
    """The events of the segments before a checkpoint come back on --resume."""
    from cdyn.engine.integrate.events import EventRecord
    from cdyn.engine.integrate.trajectory import Trajectory
    from cdyn.engine.run.checkpoint import read_checkpoint, write_checkpoint

    traj = Trajectory(t=[0.0, 0.5], q=[np.zeros(2), np.ones(2)], q_dot=[np.ones(2)] * 2)
    traj.events = [EventRecord(0.25, "a", "record", np.array([0.1, 0.2]),
                               np.array([0.3, 0.4])),
                   EventRecord(0.4, "b", "record", np.array([0.5, 0.6]),
                               np.array([0.7, 0.8]))]
    path = tmp_path / "x.checkpoint.h5"
    write_checkpoint(path, "digest", 1, 0.5, np.ones(2), np.ones(2), traj, 0.1, ["u", "v"])
    back = read_checkpoint(path, "digest")["traj"].events
    assert [(e.t, e.name, e.kind) for e in back] == [(0.25, "a", "record"),
                                                   (0.4, "b", "record")]
    assert np.array_equal(np.array([e.q for e in back]), [[0.1, 0.2], [0.5, 0.6]])
    assert np.array_equal(np.array([e.q_dot for e in back]), [[0.3, 0.4], [0.7, 0.8]])


def test_the_events_group_reads_with_xarray_on_named_dimensions(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    out = tmp_path / "osc.h5"
    cli_ok("run", write_spec(tmp_path, OSCILLATOR), "-o", out, "-q")
    with xr.open_datatree(out, engine="h5netcdf") as tree:
        group = tree["events"].to_dataset(inherit=False)
        assert group["t"].dims == ("event",) and group["name"].dims == ("event",)
        assert group["q"].dims == ("event", "coordinate")
        assert group["q_dot"].dims == ("event", "coordinate")
        assert group["t"].attrs["units"] == "[t]" and group.sizes["event"] == 6
