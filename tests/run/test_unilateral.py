"""`constraints.unilateral`: impacts, contact, release and Zeno sequences, against closed
forms written here (the default backend: compiled for the methods with a C driver, which
runs the smooth phases in C; BDF and LSODA, and the explicit `python` cases, on Python).

- the bouncing ball (h, e): impact k at t1 (1 + 2e + ... + 2e^(k-1)), t1 = sqrt(2h/g),
  rebound speed e^k sqrt(2gh), apex h e^(2k), rest at t1 (1 + e)/(1 - e);
- the particle on a circle of radius R from the top with speed v0: it leaves at
  cos(theta) = 2/3 + v0^2/(3gR) with speed^2 = v0^2 + 2gR(1 - cos(theta)), then a parabola;
- the string pendulum with v0^2 = 3gL: slack at cos(theta) = -1/3 (from the bottom) with
  speed^2 = gL/3, a parabola until |r| = L again (the root of a quartic in t, found here
  with brentq on the closed-form parabola), then held by the string (impact with e = 0);
- the chain drop: no penetration beyond the tolerance, E never rises, every impact has
  delta_T <= 0 and impulses >= 0, at rest on the floor at the end.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.optimize import brentq

import cdyn
from cdyn.engine.run.backends import UNILATERAL_REASON
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import cli_code_out, write_spec

CONTACT = Path(__file__).resolve().parents[2] / "specs" / "contact"
G = 9.81


def _ball(tmp_path, e=0.5, h=1.0, extra=""):
    return write_spec(tmp_path, f"""
cdyn: 1
name: ball
parameters: {{g: {G}, h: {h}, e: {e}}}
coordinates: [y]
potential: g*y
constraints:
  unilateral:
    - {{gap: y, restitution: e, name: floor}}
initial: {{q: {{y: h}}, q_dot: {{y: 0}}}}
simulate: {{t_end: 2, rtol: 1e-12, atol: 1e-12}}
output: {{samples: 201}}
{extra}
""")


def _run(path, **request):
    return simulate(load_spec(path), RunRequest(**request))


@pytest.mark.parametrize("method,backend", [
    ("DOP853", "auto"), ("RK45", "auto"), ("Radau", "auto"), ("BDF", "auto"),
    ("LSODA", "auto"), ("DOP853", "python"), ("Radau", "python")])
def test_the_bouncing_ball_impacts_and_comes_to_rest_at_the_zeno_time(tmp_path, method,
                                                                      backend):
    h, e = 1.0, 0.5
    sim = _run(_ball(tmp_path, e, h), method=method, backend=backend)
    assert sim.solver_info["backend"] == ("python" if backend == "python" or method in (
        "BDF", "LSODA") else "compiled")
    traj = sim.traj
    assert traj.status == "ok"
    t1, v0 = math.sqrt(2 * h / G), math.sqrt(2 * G * h)
    impacts = [r for r in traj.events if r.kind == "impact"]
    contacts = [r for r in traj.events if r.kind == "contact"]
    for k, r in enumerate(impacts[:8]):  # later ones are below the tolerances' scale
        expected = t1 + sum(2 * e ** j * v0 / G for j in range(1, k + 1))
        assert abs(r.t - expected) < 1e-9
        assert abs(r.q_dot[0] - e ** (k + 1) * v0) < 1e-8  # the rebound speed
        assert abs(r.q[0]) < 1e-12
    t_rest = t1 * (1 + e) / (1 - e)
    assert len(contacts) == 1 and abs(contacts[0].t - t_rest) < 1e-6
    # then it rests on the floor: g = 0 to the tolerance, held by the force m g
    t = np.asarray(traj.t)
    after = t > t_rest + 1e-3
    assert after.any()
    assert np.max(np.abs(sim.data["unilateral_gap"][after])) < 1e-11
    assert np.all(sim.data["unilateral_active"][after] == 1)
    assert np.allclose(sim.data["unilateral_force"][after], G, rtol=1e-9)
    assert np.all(sim.data["unilateral_active"][t < t1] == 0)
    assert traj.n_steps < 600  # a bounded number of steps: no stall, no creep
    # the energy lost in the impacts is a jump of W: the balance stays at the methods'
    # global error (3e-14 for DOP853, 8e-10 for BDF, of E0 = g h = 9.81)
    assert np.max(np.abs(sim.data["energy_balance"])) < 1e-9 * G * h
    for _, delta_T, lam in traj.impacts:
        assert delta_T <= 0 and np.all(lam >= 0)


def test_the_ball_apexes_are_h_e_to_the_2k(tmp_path):
    h, e = 1.0, 0.6
    extra = "events:\n  - {name: apex, when: y_dot, direction: falling}\n"
    result = cdyn.run(_ball(tmp_path, e, h, extra), output=False)
    apex = np.array(result.events.name) == "apex"
    heights = result.events.q[apex, 0]
    k = np.arange(1, 7)
    assert np.max(np.abs(heights[:6] - h * e ** (2 * k))) < 1e-9


def test_the_result_file_holds_gaps_active_rows_forces_and_the_events(tmp_path):
    out = tmp_path / "ball.h5"
    code, text = cli_code_out("run", CONTACT / "bouncing_ball.yaml", "-o", out, "--json")
    assert code == 0
    summary = json.loads(text)
    assert summary["events"]["by_kind"]["contact"] == 1
    assert summary["events"]["by_kind"]["impact"] == summary["events"]["count"] - 1
    assert summary["solver"]["backend"] == "compiled"
    with h5py.File(out, "r") as f:
        n = len(f["t"])
        assert f["unilateral_gap"].shape == f["unilateral_active"].shape == (n, 1)
        assert f["unilateral_force"].shape == (n, 1)
        assert list(f["unilateral_gap"].attrs["names"]) == ["floor"]
        kinds = {s.decode() for s in f["events/kind"][()]}
        assert kinds == {"impact", "contact"}
        assert set(s.decode() for s in f["events/name"][()]) == {"floor"}
        assert np.all(f["unilateral_gap"][()] >= -1e-12)


def test_unilateral_rows_beside_nonholonomic_ones_fall_back_to_python_with_the_reason(
        tmp_path):
    # a ball rolling on the floor without slipping sideways (x_dot = 0): a nonholonomic
    # row, whose row of A the active rows would follow in the compiled libraries
    text = (CONTACT / "bouncing_ball.yaml").read_text().replace(
        "coordinates: [y]", "coordinates: [x, y]").replace(
        "constraints:\n", "constraints:\n  nonholonomic: [x_dot]\n").replace(
        "initial: {q: {y: h}, q_dot: {y: 0}}", "initial: {q: {x: 0, y: h}, q_dot: {x: 0, y: 0}}")
    path = write_spec(tmp_path, text)
    result = cdyn.run(path, output=False, backend="auto")
    assert result.solver["backend"] == "python"
    assert result.solver["backend_note"] == f"python ({UNILATERAL_REASON})"
    code, text = cli_code_out("run", path, "-o", tmp_path / "b.h5", "--backend", "compiled")
    assert code == 2 and "unilateral" in text


def test_a_particle_leaves_the_circle_at_the_closed_form_angle(tmp_path):
    R, v0 = 1.0, 0.5
    sim = _run(CONTACT / "sphere_slide.yaml")
    kinds = [r.kind for r in sim.traj.events]
    assert kinds == ["contact", "release"]
    release = sim.traj.events[1]
    cos_theta = 2 / 3 + v0 ** 2 / (3 * G * R)
    sin_theta = math.sqrt(1 - cos_theta ** 2)
    speed = math.sqrt(v0 ** 2 + 2 * G * R * (1 - cos_theta))
    assert abs(release.q[1] / R - cos_theta) < 1e-8
    assert np.allclose(release.q, [R * sin_theta, R * cos_theta], atol=1e-8)
    assert np.allclose(release.q_dot, [speed * cos_theta, -speed * sin_theta], atol=1e-8)
    # then a parabola from the release state (closed form), off the surface
    t = np.asarray(sim.traj.t)
    s = t[t > release.t] - release.t
    q = np.asarray(sim.traj.q)[t > release.t]
    x = R * sin_theta + speed * cos_theta * s
    y = R * cos_theta - speed * sin_theta * s - G * s ** 2 / 2
    assert np.max(np.abs(q[:, 0] - x)) < 1e-7 and np.max(np.abs(q[:, 1] - y)) < 1e-7
    assert np.all(sim.data["unilateral_gap"][t > release.t] > 0)
    assert np.all(sim.data["unilateral_force"][t < release.t] > 0)  # pushing until then


def test_the_string_goes_slack_flies_free_and_is_caught(tmp_path):
    L = 1.0
    sim = _run(CONTACT / "string_pendulum.yaml")
    events = sim.traj.events
    assert [r.kind for r in events] == ["contact", "release", "impact", "contact"]
    release, impact = events[1], events[2]
    cos_theta = -1 / 3  # from the bottom: the mass is at y = -L cos(theta) = L/3
    sin_theta = math.sqrt(1 - cos_theta ** 2)
    speed = math.sqrt(G * L / 3)
    r0 = np.array([L * sin_theta, -L * cos_theta])
    v_r = np.array([speed * cos_theta, speed * sin_theta])  # tangent, counter-clockwise
    assert np.allclose(release.q, r0, atol=1e-8)
    assert np.allclose(release.q_dot, v_r, atol=1e-7)

    def position(s):
        return r0 + v_r * s + np.array([0.0, -G / 2]) * s ** 2

    # the catch: |r(s)| = L again, the first root after the release
    s_catch = brentq(lambda s: L ** 2 - position(s) @ position(s), 0.01, 2.0)
    assert abs(impact.t - release.t - s_catch) < 1e-7
    assert np.allclose(impact.q, position(s_catch), atol=1e-7)
    # e = 0: the radial velocity is removed, the tangential one kept
    radial = impact.q / L
    assert abs(impact.q_dot @ radial) < 1e-9
    v_before = v_r + np.array([0.0, -G]) * s_catch
    tangent = np.array([-radial[1], radial[0]])
    assert abs(impact.q_dot @ tangent - v_before @ tangent) < 1e-7
    # free flight in between: inside the circle
    t = np.asarray(sim.traj.t)
    flight = (t > release.t) & (t < impact.t)
    assert np.all(sim.data["unilateral_gap"][flight] > 0)
    assert np.all(sim.data["unilateral_active"][flight] == 0)
    for _, delta_T, lam in sim.traj.impacts:
        assert delta_T < 0 and np.all(lam >= 0)
    assert np.max(np.abs(sim.data["energy_balance"])) < 1e-8


def test_a_chain_dropped_on_a_floor_comes_to_rest_without_penetration():
    sim = _run(CONTACT / "chain_drop.yaml")
    assert sim.traj.status == "ok"
    gap, energy = sim.data["unilateral_gap"], sim.data["energy"]
    assert gap.shape[1] == 3
    assert gap.min() > -1e-9  # no penetration beyond the tolerance
    assert np.max(np.diff(energy)) < 1e-8 * max(1.0, np.abs(energy).max())
    assert np.all(sim.data["unilateral_active"][-1] == 1)
    assert np.max(np.abs(np.asarray(sim.traj.q_dot)[-1][1::2])) < 1e-9  # at rest in y
    assert sim.traj.impacts
    for _, delta_T, lam in sim.traj.impacts:
        assert delta_T <= 1e-12 and np.all(lam >= 0)
    names = {r.name for r in sim.traj.events}
    assert names <= {f"constraints.unilateral[i={i}]" for i in (1, 2, 3)}


def test_a_start_below_the_floor_is_refused_with_the_row_and_value(tmp_path):
    path = _ball(tmp_path, 0.5, -0.25)
    code, text = cli_code_out("run", path, "-o", tmp_path / "b.h5")
    assert code == 2
    assert "constraints.unilateral[0]" in text and "-0.25" in text and "floor" in text


def test_a_ball_resting_on_the_floor_at_the_start_stays_there(tmp_path):
    sim = _run(_ball(tmp_path, 0.5, 0.0))
    assert [r.kind for r in sim.traj.events] == ["contact"]
    assert sim.traj.events[0].t == 0.0
    assert np.max(np.abs(np.asarray(sim.traj.q))) < 1e-12


def test_formulations_without_a_velocity_jump_are_refused(tmp_path):
    code, text = cli_code_out("run", _ball(tmp_path), "-o", tmp_path / "b.h5",
                              "--formulation", "constraint-velocity")
    assert code == 2 and "unilateral" in text


def test_spec_errors_name_the_field_and_line(tmp_path):
    base = """
cdyn: 1
name: bad
parameters: {{g: 9.81, e: 2}}
coordinates: [x, y]
potential: g*y
constraints:
  unilateral:
{rows}
initial: {{q: {{x: 0, y: 1}}, q_dot: {{x: 0, y: 0}}}}
"""
    cases = {
        "    - {gap: y_dot}": ("constraints.unilateral[0].gap", "velocities"),
        "    - {gap: y, restitution: 1.5}": ("constraints.unilateral[0].restitution",
                                               "[0, 1]"),
        "    - {gap: y, restitution: e}": ("constraints.unilateral[0].restitution", "2"),
        "    - {gap: y, restitutoin: 0}": ("constraints.unilateral[0].restitutoin",
                                           "did you mean 'restitution'"),
        "    - 'g - 1'": ("constraints.unilateral[0]", "no coordinate"),
        "    - {restitution: 0}": ("constraints.unilateral[0]", "missing key 'gap'"),
    }
    for rows, (field, words) in cases.items():
        with pytest.raises(cdyn.SpecError) as info:
            load_spec_text(base.format(rows=rows))
        problems = [(p.field, p.message, p.line) for p in info.value.problems]
        assert any(f == field and words in m and line == 9 for f, m, line in problems), \
            (rows, problems)


def test_family_rows_are_named_by_their_index(tmp_path):
    spec = load_spec(CONTACT / "chain_drop.yaml")
    assert [r.name for r in spec.unilateral] == [f"constraints.unilateral[i={i}]"
                                                 for i in (1, 2, 3)]
    assert [str(r.gap) for r in spec.unilateral] == ["y1", "y2", "y3"]
    assert all(r.restitution == 0 for r in spec.unilateral)


def test_a_checkpointed_run_keeps_the_rows_state_across_its_segments(tmp_path):
    plain = cdyn.run(CONTACT / "string_pendulum.yaml", output=False)
    code, text = cli_code_out("run", CONTACT / "string_pendulum.yaml", "-o",
                              tmp_path / "s.h5", "--checkpoint-every", "0.3")
    assert code == 0
    split = cdyn.open_result(tmp_path / "s.h5")
    assert list(split.events.kind) == list(plain.events.kind) == [
        "contact", "release", "impact", "contact"]
    assert np.max(np.abs(split.events.t - plain.events.t)) < 1e-8
    assert np.all(split.extras["unilateral_active"][split.t > 1.2] == 1)


def test_the_string_tension_is_written_with_the_constraint_forces(tmp_path):
    # at the bottom, launched with v0^2 = 3 g L: tension m (g + v0^2 / L) = 4 g upwards,
    # i.e. G^T f with G = (-2x, -2y) = (0, 2L): the row's force f = 2 g
    text = (CONTACT / "string_pendulum.yaml").read_text().replace(
        "output: {samples: 301}", "output: {samples: 301, include: [constraint_force]}")
    result = cdyn.run(write_spec(tmp_path, text), output=tmp_path / "s.h5")
    force, row = result.extras["constraint_force"], result.extras["unilateral_force"]
    assert np.allclose(force[0], [0.0, 4 * G], atol=1e-9)
    assert abs(row[0, 0] - 2 * G) < 1e-9
    flight = result.extras["unilateral_active"][:, 0] == 0
    assert flight.any() and np.all(force[flight] == 0) and np.all(row[flight] == 0)
