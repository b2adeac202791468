"""The spec's `events` on the compiled backend (csrc/uk_events.c): every C method locates
them on its own dense output (DOP853's and RK45's interpolants, Radau's collocation
polynomial) by the Python locator's rule.

Every expected time is a closed form computed here: the pendulum's period 4 K(k)/omega0
with k = sin(theta0/2) (scipy.special.ellipk), free fall to a height at
t = sqrt(2 (h - y) / g), the zeros (k + 1/2) pi / omega of cos(omega t), and the zeros
0.3 and 0.6 of a quadratic along a uniform motion x = v t. The two backends are each held
to the closed form within the run's tolerance, and so to each other within twice it,
never to each other's digits.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy.special import ellipk

import cdyn
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec_text
from tests.helpers import cli_ok, write_spec

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

COMPILED_METHODS = ("DOP853", "RK45", "Radau")
G = 9.81

THETA0, OMEGA0 = 1.0, math.sqrt(G)  # unit length: omega0^2 = g / L
#: The pendulum on x^2 + y^2 = 1, released at rest at theta0 from the downward vertical:
#: x_dot falls through zero at the right turning point once per period (t = T, 2T).
PENDULUM = f"""
cdyn: 1
name: pendulum_events
coordinates: [x, y]
parameters: {{g: {G}}}
potential: g*y
constraints: {{holonomic: ["x**2 + y**2 - 1"]}}
initial: {{q: {{x: {math.sin(THETA0)!r}, y: {-math.cos(THETA0)!r}}}, q_dot: {{x: 0, y: 0}}}}
simulate: {{t_end: 4.5, rtol: 1e-10, atol: 1e-12}}
output: {{samples: 11}}
events:
  - {{name: right_turn, when: x_dot, direction: falling}}
"""
#: The tolerance of PENDULUM's event times and states (rtol 1e-10 over two periods).
PENDULUM_TOL = 1e-9

H, LANDING = 1.0, 0.2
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
  - {{name: apex_never, when: y_dot, direction: rising}}
  - {{name: halfway, when: "y - {H / 2}", direction: falling}}
  - {{name: landed, when: "y - {LANDING}", direction: falling, action: stop}}
  - {{name: below, when: "y - {LANDING / 2}", direction: falling}}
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
OSCILLATOR_TOL = 1e-8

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
simulate: {{t_end: 1, rtol: 1e-6, atol: 1e-9}}
output: {{samples: 3}}
events:
  - {{name: quadratic, when: "(x - 0.3)*(x - 0.6)"}}
"""


def test_the_c_locator_probes_each_step_as_the_python_one():
    """C and Python see the same crossings only with the same probes per step."""
    from cdyn.engine.compiled import sources
    from cdyn.engine.integrate.events import PROBES_PER_STEP

    text = (sources.CSRC / "uk_events.c").read_text()
    (probes,) = re.findall(r"#define EVENT_PROBES_PER_STEP (\d+)", text)
    assert int(probes) == PROBES_PER_STEP


def _simulate(text: str, backend: str, method: str, **request):
    sim = simulate(load_spec_text(text), RunRequest(backend=backend, method=method,
                                                    **request))
    assert sim.solver_info["backend"] == backend, sim.solver_info["backend_note"]
    assert sim.solver_info["method"] == method
    return sim


@pytest.mark.parametrize(("backend", "method"), [
    *((b, m) for b in ("python", "compiled") for m in COMPILED_METHODS
      if (b, m) != ("python", "Radau")),
    # scipy's Radau takes ~2600 steps at rtol 1e-10 here, 3-13 s: the slow suite's
    pytest.param("python", "Radau", marks=pytest.mark.slow)])
def test_the_pendulum_period_from_record_events(backend, method):
    period = 4 * ellipk(math.sin(THETA0 / 2) ** 2) / OMEGA0
    sim = _simulate(PENDULUM, backend, method)
    events = sim.traj.events
    assert sim.traj.status == "ok" and sim.traj.stopped_by is None
    count = int(4.5 // period)
    assert count == 2 and len(events) == count
    assert {e.name for e in events} == {"right_turn"} and {e.kind for e in events} == {
        "record"}
    times = np.array([e.t for e in events])
    assert np.max(np.abs(times - period * np.arange(1, count + 1))) < PENDULUM_TOL
    # at the right turning point: at rest at theta0 again
    q = np.array([e.q for e in events])
    assert np.max(np.abs(q - [math.sin(THETA0), -math.cos(THETA0)])) < PENDULUM_TOL
    assert np.max(np.abs([e.q_dot for e in events])) < PENDULUM_TOL


@pytest.mark.parametrize("formulation", ["baumgarte", "constraint-velocity", "standard"])
def test_the_period_on_every_compiled_formulation(formulation):
    """The event state of constraint-velocity is its full [q, q_dot] (solved in C)."""
    period = 4 * ellipk(math.sin(THETA0 / 2) ** 2) / OMEGA0
    sim = _simulate(PENDULUM, "compiled", "DOP853", formulation=formulation)
    times = np.array([e.t for e in sim.traj.events])
    assert len(times) == 2
    assert np.max(np.abs(times - period * np.arange(1, 3))) < PENDULUM_TOL
    assert np.max(np.abs([e.q_dot for e in sim.traj.events])) < PENDULUM_TOL


@pytest.mark.parametrize("method", COMPILED_METHODS)
def test_a_stop_event_ends_the_compiled_run_at_the_closed_form_time(method):
    sim = _simulate(FREE_FALL, "compiled", method)
    traj = sim.traj
    t_half, t_land = math.sqrt(2 * (H - H / 2) / G), math.sqrt(2 * (H - LANDING) / G)
    assert traj.status == "ok"
    assert traj.message.startswith("stopped by event 'landed' at t=")
    assert abs(float(traj.message.split("t=")[1]) - t_land) < 1e-9
    # the events before the stop are kept, none after it (`below` never happens)
    assert [(e.name, e.kind) for e in traj.events] == [("halfway", "record"),
                                                       ("landed", "stop")]
    assert abs(traj.events[0].t - t_half) < 1e-9 and abs(traj.events[1].t - t_land) < 1e-9
    assert abs(traj.events[1].q[0] - LANDING) < 1e-9
    assert abs(traj.events[1].q_dot[0] + G * t_land) < 1e-9
    assert traj.t_last == traj.events[1].t
    # the samples stop at the event: the last one is the last grid time before it
    grid = np.linspace(0, 2, 201)
    assert np.array_equal(np.asarray(sim.data["t"]), grid[grid <= t_land])
    y = np.asarray(sim.data["q"])[:, 0]
    assert np.max(np.abs(y - (H - G * grid[grid <= t_land] ** 2 / 2))) < 1e-9


@pytest.mark.parametrize("method", COMPILED_METHODS)
def test_several_events_in_one_step_are_all_found_in_time_order(method):
    sim = _simulate(UNIFORM, "compiled", method)
    events = sim.traj.events
    assert [e.t for e in events] == pytest.approx([0.3 / V, 0.6 / V], abs=1e-12)
    assert [float(e.q[0]) for e in events] == pytest.approx([0.3, 0.6], abs=1e-12)
    if method != "Radau":  # the explicit methods' steps grow to span both zeros
        (step,) = [(t - h, t) for t, h in sim.traj.steps if t - h < events[0].t <= t]
        assert step[0] < events[1].t <= step[1]


@pytest.mark.parametrize("method", COMPILED_METHODS)
def test_both_backends_find_the_same_events_to_tolerance(method):
    zeros = (np.arange(4) + 0.5) * math.pi / OMEGA  # the zeros of cos(2 t) below t_end
    zeros = zeros[zeros < 5]
    expected = {"down": zeros[0::2], "up": zeros[1::2], "any": zeros}
    found = {}
    for backend in ("python", "compiled"):
        events = _simulate(OSCILLATOR, backend, method).traj.events
        times = np.array([e.t for e in events])
        assert np.all(np.diff(times) >= 0)  # in time order
        names = np.array([e.name for e in events])
        for name, closed in expected.items():
            assert np.max(np.abs(times[names == name] - closed)) < OSCILLATOR_TOL, name
        found[backend] = times
    assert len(found["python"]) == len(found["compiled"]) == 2 * len(zeros)
    assert np.max(np.abs(found["python"] - found["compiled"])) < 2 * OSCILLATOR_TOL


@pytest.mark.parametrize("method", COMPILED_METHODS)
def test_record_events_change_no_compiled_step_or_sample(method):
    """Events are found on the dense output, never by stepping onto them."""
    with_events = _simulate(OSCILLATOR, "compiled", method)
    without = _simulate(OSCILLATOR.split("events:")[0], "compiled", method)
    assert len(with_events.traj.events) == 6 and not without.traj.events
    assert list(with_events.traj.steps) == list(without.traj.steps)
    assert np.array_equal(with_events.data["q"], without.data["q"])
    assert np.array_equal(with_events.data["q_dot"], without.data["q_dot"])


def test_more_events_than_one_call_buffers_are_all_kept():
    """A run with more events than the C buffer's rows pauses to empty it: none lost."""
    from cdyn.engine.compiled.driver import EVENT_BUFFER_ROWS

    t_end = 250.0
    text = OSCILLATOR.replace("t_end: 5, rtol: 1e-11", f"t_end: {t_end}, rtol: 1e-10")
    events = _simulate(text, "compiled", "DOP853").traj.events
    zeros = (np.arange(200) + 0.5) * math.pi / OMEGA
    zeros = zeros[zeros < t_end]
    assert len(events) == 2 * len(zeros) > EVENT_BUFFER_ROWS
    times = np.array([e.t for e in events if e.name == "any"])
    assert np.max(np.abs(times - zeros)) < 1e-6


def test_checkpoint_segments_keep_every_compiled_event_once(tmp_path):
    out = tmp_path / "ckpt.h5"
    cdyn.run(write_spec(tmp_path, OSCILLATOR), output=out, backend="compiled",
             checkpoint_every=1.0)
    result = cdyn.open_result(out)
    assert result.solver["backend"] == "compiled"
    zeros = (np.arange(4) + 0.5) * math.pi / OMEGA
    zeros = zeros[zeros < 5]
    names = np.array(result.events.name)
    assert len(result.events) == 2 * len(zeros)
    assert np.max(np.abs(result.events.t[names == "any"] - zeros)) < OSCILLATOR_TOL


def test_a_stop_in_a_later_compiled_checkpoint_segment_ends_the_run(tmp_path):
    out = tmp_path / "fall.h5"
    cdyn.run(write_spec(tmp_path, FREE_FALL), output=out, backend="compiled",
             checkpoint_every=0.1)
    result = cdyn.open_result(out)
    assert result.status == "ok" and result.message.startswith("stopped by event 'landed'")
    assert list(result.events.name) == ["halfway", "landed"]
    assert abs(result.events.t[1] - math.sqrt(2 * (H - LANDING) / G)) < 1e-9


def test_a_spec_with_events_is_never_a_warm_run(tmp_path):
    """A warm run reads no spec expression, so it could not generate the event functions:
    no manifest is kept for such a spec, and every run of it finds its events."""
    path = write_spec(tmp_path, FREE_FALL)
    for k in range(2):
        summary = json.loads(cli_ok("run", path, "-o", tmp_path / f"{k}.h5", "--json"))
        assert summary["solver"]["backend"] == "compiled"
        assert summary["solver"]["warm"] != "warm"
        assert summary["events"]["by_kind"] == {"record": 1, "stop": 1}
