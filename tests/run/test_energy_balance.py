"""The energy balance of a run: B = E - E(0) - W with W integrated as a state.

E = q_dot^T M q_dot / 2 + V and W, the work of every force but -dV/dq (impressed forces,
damping, constraint forces, the explicit rates of M and V), are written with B; B vanishes
along the true motion, so |B| is the integration error, in driven and damped runs too.
The expectations come from closed forms (the damped oscillator's W by quadrature of its
closed-form solution; the constant-speed particle, whose kinetic energy cannot change, so
that W = g (y - y0)), the paper's reduced equation of Example 1 integrated with scipy, and
the conservation of a pendulum's energy.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from scipy.integrate import quad

from cdyn.engine.compiled import driver as compiled_driver
from cdyn.engine.formulations import FORMULATIONS
from cdyn.engine.run import stream
from cdyn.engine.run.simulate import RunRequest, run, simulate
from cdyn.engine.spec.document import load_spec_text
from tests.cases import PENDULUM
from tests.reference.solutions import ref_ex01

BACKENDS = ["python", "compiled"]
#: (backend, method) pairs the explicit methods run on: RK45 only in C (scipy's RK45 on the
#: Python backend is the DOP853 path's driver with another tableau).
EXPLICIT = [("python", "DOP853"), ("compiled", "DOP853"), ("compiled", "RK45")]

#: m x'' = -k x - c x_dot, x(0) = 1, x_dot(0) = 0 (underdamped).
DAMPED = """
cdyn: 1
name: damped
coordinates: [x]
parameters: {m: 2, k: 3, c: 0.4}
mass: [[m]]
potential: k*x**2/2
forces: [-c*x_dot]
initial: {q: {x: 1}, q_dot: {x: 0}}
simulate: {t_end: 10, rtol: 1e-10, atol: 1e-12}
output: {samples: 51}
"""

#: Example 1 (the moving parabola, explicit t) with its spring forces as a potential.
EX01_POTENTIAL = """
cdyn: 1
name: ex01_potential
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1}
potential: k1*x1**2/2 + k2*x2**2/2
constraints:
  holonomic: [x1 - x2**2/2 - g*sin(t)]
initial: {q: {x2: 0.5}, q_dot: {x2: 0.5}}
simulate: {t_end: 20, rtol: 1e-11, atol: 1e-13}
output: {samples: 201}
"""

#: A point at constant speed v in gravity: psi = x_dot^2 + y_dot^2 - v^2 is scleronomic
#: but not homogeneous of degree 1 in the velocities, so its force does work.
CONSTANT_SPEED = """
cdyn: 1
name: constant_speed
coordinates: [x, y]
parameters: {g: 2, v: 1}
potential: g*y
constraints:
  nonholonomic: [x_dot**2 + y_dot**2 - v**2]
initial: {q: {x: 0, y: 0}, q_dot: {x: 1, y: 0}}
simulate: {t_end: 5, rtol: 1e-10, atol: 1e-12}
output: {samples: 101}
"""

#: A damped unit pendulum in Cartesian coordinates (work by damping; none by the rod).
DAMPED_PENDULUM = """
cdyn: 1
name: damped_pendulum
coordinates: [x, y]
parameters: {g: 9.81, c: 0.3}
potential: g*y
forces: [-c*x_dot, -c*y_dot]
constraints: {holonomic: ["x**2 + y**2 - 1"]}
initial: {q: {x: 1, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 4, rtol: 1e-10, atol: 1e-12}
output: {samples: 81}
"""


def _sim(text, **request):
    sim = simulate(load_spec_text(text, "<test>"), RunRequest(**request))
    assert sim.traj.status == "ok", sim.traj.message
    return sim


def _damped_closed_form(t, c=0.4):
    """W(t) = -int_0^t c x_dot^2 ds of the damped oscillator, integrated by hand.

    x = e^{-gamma s} (cos wd s + gamma/wd sin wd s), so x_dot = -C e^{-gamma s} sin wd s
    with C = wd + gamma^2/wd, and x_dot^2 = C^2/2 e^{-2 gamma s} (1 - cos 2 wd s)."""
    m, k = 2.0, 3.0
    gamma = c / (2 * m)
    wd = math.sqrt(k / m - gamma**2)
    C = wd + gamma**2 / wd
    t = np.asarray(t, dtype=float)
    a, w = 2 * gamma, 2 * wd
    plain = (1 - np.exp(-a * t)) / a
    # int_0^t e^{-a s} cos(w s) ds
    oscillating = (a + np.exp(-a * t) * (w * np.sin(w * t) - a * np.cos(w * t))) / (a**2 + w**2)
    return -c * C**2 / 2 * (plain - oscillating)


def test_closed_form_work_matches_quadrature():
    """The hand integral above against scipy's quadrature of c x_dot^2."""
    m, k, c = 2.0, 3.0, 0.4
    gamma = c / (2 * m)
    wd = math.sqrt(k / m - gamma**2)

    def x_dot(s):
        return -math.exp(-gamma * s) * (wd + gamma**2 / wd) * math.sin(wd * s)

    for t in (0.7, 3.0, 10.0):
        W = -quad(lambda s: c * x_dot(s) ** 2, 0.0, t, epsabs=1e-13, limit=200)[0]
        assert _damped_closed_form([t])[0] == pytest.approx(W, rel=1e-11)


@pytest.mark.parametrize(("backend", "method"), EXPLICIT)
def test_damped_oscillator_work_is_the_damping_integral(backend, method):
    sim = _sim(DAMPED, backend=backend, method=method)
    assert (sim.solver_info["backend"], sim.solver_info["method"]) == (backend, method)
    t = np.asarray(sim.traj.t)
    W_ref = _damped_closed_form(t)
    np.testing.assert_allclose(sim.data["work"], W_ref, rtol=0, atol=1e-8)
    assert W_ref[-1] < -1.0  # the damping takes most of E(0) = 1.5
    np.testing.assert_allclose(sim.data["energy"][0], 1.5, rtol=1e-15)
    assert sim.metrics["max_abs_energy_balance"] < 1e-8
    # damped: the energy is not conserved, so no drift of it is reported
    assert not any(key.startswith(("max_rel_drift", "growth_exponent_drift"))
                   for key in sim.metrics)


@pytest.mark.parametrize("backend", BACKENDS)
def test_driven_example1_balances_while_its_energy_changes(tmp_path, backend):
    out = tmp_path / "ex01.h5"
    result = run(load_spec_text(EX01_POTENTIAL, "<test>"), out, RunRequest(backend=backend),
                 progress=False)
    assert result.status == "ok", result.message
    with h5py.File(out, "r") as f:
        t, E, W, B = (f[k][()] for k in ("t", "energy", "work", "energy_balance"))
        metrics = dict(f["metrics"].attrs)
        assert "energy" not in f["invariants"]
        # netCDF: the three series hang on the t dimension scale
        for name in ("energy", "work", "energy_balance"):
            assert f[name].dims[0][0] == f["t"]
    q, v = ref_ex01(t)
    E_ref = 0.5 * (v**2).sum(axis=1) + 0.5 * q[:, 0] ** 2 - 0.5 * q[:, 1] ** 2
    np.testing.assert_allclose(E, E_ref, rtol=0, atol=1e-7)
    assert np.ptp(E) > 0.5  # the moving parabola pumps energy in and out
    np.testing.assert_allclose(B, E - E[0] - W, rtol=0, atol=1e-12)
    assert metrics["max_rel_energy_balance"] < 1e-8
    assert metrics["max_abs_energy_balance"] == pytest.approx(np.abs(B).max(), rel=1e-12)
    assert not any("drift_energy" in key for key in metrics)
    assert "max_abs_energy_balance" in result.summary["metrics"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_conservative_pendulum_keeps_its_drift_and_does_no_work(backend):
    sim = _sim(PENDULUM, backend=backend)
    assert "max_rel_drift_energy" in sim.metrics
    W = np.asarray(sim.data["work"])
    assert np.abs(W).max() < 1e-8  # the rod's force is normal to the velocity
    E = np.asarray(sim.data["energy"])
    np.testing.assert_allclose(sim.data["energy_balance"], E - E[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(E, sim.data["invariants"][:, 0], rtol=0, atol=1e-14)


@pytest.mark.parametrize("backend", BACKENDS)
def test_constant_speed_constraint_force_does_the_work(backend):
    sim = _sim(CONSTANT_SPEED, backend=backend)
    y = np.asarray(sim.data["q"])[:, 1]
    E = np.asarray(sim.data["energy"])
    assert np.ptp(E) > 1.0  # it climbs and falls at constant speed
    # |q_dot| = v throughout: E - E0 = g (y - y0), and all of it is the constraint's work
    np.testing.assert_allclose(sim.data["work"], 2.0 * (y - y[0]), rtol=0, atol=1e-8)
    assert sim.metrics["max_rel_energy_balance"] < 1e-9
    assert "max_rel_drift_energy" not in sim.metrics


@pytest.mark.parametrize("backend", BACKENDS)
def test_balance_converges_with_the_tolerance(backend):
    coarse = _sim(DAMPED, backend=backend, rtol=1e-6, atol=1e-8)
    fine = _sim(DAMPED, backend=backend, rtol=1e-9, atol=1e-11)
    ratio = coarse.metrics["max_abs_energy_balance"] / fine.metrics["max_abs_energy_balance"]
    assert ratio > 10


@pytest.mark.parametrize(("backend", "method"), EXPLICIT)
@pytest.mark.parametrize("formulation", sorted(FORMULATIONS))
def test_every_formulation_balances_a_damped_constrained_run(backend, method, formulation):
    sim = _sim(DAMPED_PENDULUM, backend=backend, formulation=formulation, method=method)
    info = sim.solver_info
    assert (info["formulation"], info["backend"], info["method"]) == (formulation, backend,
                                                                      method)
    if formulation == "constraint-velocity":  # it re-chooses its dependent velocity once:
        assert sim.traj.n_restarts >= 1       # W must run on through the restart
    W = np.asarray(sim.data["work"])
    assert W[-1] < -1.0  # the damping has taken a good part of the energy
    assert sim.metrics["max_rel_energy_balance"] < 1e-8, sim.metrics


@pytest.mark.parametrize("backend", BACKENDS)
def test_radau_balances_with_the_work_state(backend):
    sim = _sim(DAMPED_PENDULUM, backend=backend, method="Radau", formulation="projection")
    assert sim.metrics["max_rel_energy_balance"] < 1e-7, sim.metrics


def test_no_work_state_without_potential_or_kinetic_energy():
    sim = _sim(DAMPED.replace("potential: k*x**2/2\n", "").replace(
        "forces: [-c*x_dot]", "forces: [-k*x - c*x_dot]"), backend="python")
    assert "work" not in sim.data and "energy" not in sim.data
    assert not any("energy" in key for key in sim.metrics)
    assert len(sim.traj.work) == 0


def test_checkpointed_run_carries_the_work_across_segments(tmp_path):
    out = tmp_path / "c.h5"
    result = run(load_spec_text(DAMPED, "<test>"), out, RunRequest(backend="python"),
                 progress=False, checkpoint_every=2.5)
    assert result.status == "ok"
    with h5py.File(out, "r") as f:
        t, W = f["t"][()], f["work"][()]
        assert dict(f["metrics"].attrs)["max_abs_energy_balance"] < 1e-8
    np.testing.assert_allclose(W, _damped_closed_form(t), rtol=0, atol=1e-8)


def test_checkpointed_compiled_rk45_run_carries_the_work_across_segments(tmp_path):
    """The C RK45 driver restarted at every checkpoint boundary: W goes on from its value
    there (a W restarted at 0 would be off by W(2.5) ~ -1 after the first boundary)."""
    out = tmp_path / "c.h5"
    result = run(load_spec_text(DAMPED, "<test>"), out,
                 RunRequest(backend="compiled", method="RK45"), progress=False,
                 checkpoint_every=2.5)
    assert result.status == "ok"
    with h5py.File(out, "r") as f:
        t, W = f["t"][()], f["work"][()]
        assert f["solver"].attrs["method"] == "RK45"
    np.testing.assert_allclose(W, _damped_closed_form(t), rtol=0, atol=1e-8)


@pytest.mark.parametrize("backend", BACKENDS)
def test_sweep_tasks_on_a_reused_model_keep_the_balance(tmp_path, monkeypatch, backend):
    """A worker runs every task of a spec on the model derived for the first one: each
    task still integrates its own W (the damping integral of its own c)."""
    from cdyn.engine.batch.plan import make_plan
    from cdyn.engine.batch.tasks import make_tasks
    from cdyn.engine.batch.worker import execute_task

    monkeypatch.setenv("CDYN_CACHE_DIR", str(tmp_path / "cache"))
    spec = load_spec_text(DAMPED, "<test>")
    tasks = make_tasks(spec, make_plan(spec, grid=["c=0.2,0.4,0.8"]), {},
                       {"backend": backend})
    for task in tasks:
        row = execute_task(task, str(tmp_path))
        assert row["status"] == "ok", row["message"]
        with h5py.File(tmp_path / task.file_name, "r") as f:
            t, W = f["t"][()], f["work"][()]
            assert f["solver"].attrs["backend"] == backend
        np.testing.assert_allclose(W, _damped_closed_form(t, float(task.parameters["c"])),
                                   rtol=0, atol=1e-8)


@pytest.mark.parametrize("backend", BACKENDS)
def test_streamed_run_writes_the_same_balance(tmp_path, monkeypatch, backend):
    spec = load_spec_text(DAMPED.replace("samples: 51", "samples: 3001"), "<test>")
    run(spec, tmp_path / "memory.h5", RunRequest(backend=backend), progress=False)
    monkeypatch.setattr(stream, "STREAM_MIN_SAMPLES", 1000)
    monkeypatch.setattr(stream, "STREAM_BLOCK_ROWS", 700)
    # the compiled driver's sample window too: W comes through many windows
    monkeypatch.setattr(compiled_driver, "STREAM_WINDOW_ROWS", 64)
    run(spec, tmp_path / "streamed.h5", RunRequest(backend=backend), progress=False)
    with h5py.File(tmp_path / "memory.h5") as a, h5py.File(tmp_path / "streamed.h5") as b:
        for name in ("energy", "work", "energy_balance"):
            np.testing.assert_array_equal(a[name][()], b[name][()])
        assert dict(a["metrics"].attrs) == dict(b["metrics"].attrs)


def test_python_api_reads_the_balance_in_memory_and_from_the_file(tmp_path):
    import cdyn

    path = tmp_path / "damped.yaml"
    path.write_text(DAMPED)
    r = cdyn.run(path, output=tmp_path / "damped.h5", backend="python")
    assert set(r.balance) == {"energy", "work", "energy_balance"}
    back = cdyn.open_result(tmp_path / "damped.h5")
    for key, values in r.balance.items():
        np.testing.assert_array_equal(back.balance[key], values)
    np.testing.assert_allclose(back.balance["work"], _damped_closed_form(back.t), atol=1e-8)


def test_checkpoint_with_the_balance_opens_with_xarray_and_reads_back(tmp_path):
    """The restart file of a run with the balance keeps the netCDF layout (W at the
    samples on the t dimension, W at the boundary a scalar: no phony dimensions) and the
    resumed run reads back the W it goes on from; one without the balance has neither."""
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    from cdyn.engine.integrate.trajectory import Trajectory
    from cdyn.engine.run.checkpoint import read_checkpoint, write_checkpoint

    traj = Trajectory(t=[0.0, 0.5, 1.0], q=[np.array([1.0, 0.0])] * 3,
                      q_dot=[np.array([0.0, 1.0])] * 3, work=[0.0, -0.25, -0.75],
                      steps=[(0.5, 0.5), (1.0, 0.5)])
    q, q_dot = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    path = tmp_path / "with.checkpoint.h5"
    write_checkpoint(path, "sha", 1, 1.0, q, q_dot, traj, 0.1, ["x", "y"], -0.75)
    tree = xr.open_datatree(path, engine="h5netcdf")
    for node in tree.subtree:
        assert not any(str(d).startswith("phony_dim") for d in node.dataset.dims), node.path
    assert tree.dataset["work"].dims == () and tree.dataset["work"].item() == -0.75
    assert tree["samples"].dataset["work"].dims == ("t",)
    np.testing.assert_array_equal(tree["samples"].dataset["work"].values, traj.work)
    saved = read_checkpoint(path, "sha")
    assert saved["work"] == -0.75 and saved["traj"].work == traj.work

    plain = tmp_path / "plain.checkpoint.h5"
    write_checkpoint(plain, "sha", 1, 1.0, q, q_dot, Trajectory(
        t=traj.t, q=traj.q, q_dot=traj.q_dot, steps=traj.steps), 0.1, ["x", "y"])
    with h5py.File(plain, "r") as f:
        assert "work" not in f and "work" not in f["samples"]
    saved = read_checkpoint(plain, "sha")
    assert saved["work"] == 0.0 and saved["traj"].work == []
