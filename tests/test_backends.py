"""The compiled backend (engine/compiled.py) against the Python backend and closed forms.

Both backends run DOP853 with the same step-size control; they differ in the order of
floating-point operations, so at tight tolerances their step sequences separate at the
rounding level. They are therefore compared to the integration tolerance, and each is
compared with an independent reference (a closed form, the paper's reduced equation).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import h5py
import numpy as np
import pytest
from cdyn.cli.main import app
from cdyn.engine import compiled
from cdyn.engine.errors import SpecError
from cdyn.engine.run import RunRequest, run, simulate
from cdyn.engine.spec import load_spec_text
from typer.testing import CliRunner

from tests.benchmarks.chain import chain_spec
from tests.test_run import EX01, EX04A, reduced_example1

runner = CliRunner()
pytestmark = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    """Each test module run gets its own cache folder (the user's is never touched)."""
    folder = tmp_path_factory.getbasetemp() / "cdyn-cache"
    monkeypatch.setenv("CDYN_CACHE_DIR", str(folder))
    return folder


def both(text: str, tmp_path: Path, **request):
    """(python Simulation, compiled Simulation) of one spec text."""
    spec = load_spec_text(text, str(tmp_path / "spec.yaml"))
    py = simulate(spec, RunRequest(backend="python", **request))
    cc = simulate(spec, RunRequest(backend="compiled", **request))
    assert py.solver_info["backend"] == "python"
    assert cc.solver_info["backend"] == "compiled"
    return py, cc


def test_example1_backends_agree_and_match_reduced_equation(tmp_path):
    py, cc = both(EX01, tmp_path)
    assert py.traj.status == cc.traj.status == "ok"
    np.testing.assert_array_equal(py.data["t"], cc.data["t"])
    q_ref, v_ref = reduced_example1(cc.data["t"])
    for sim in (py, cc):
        np.testing.assert_allclose(sim.data["q"], q_ref, atol=1e-8)
        np.testing.assert_allclose(sim.data["q_dot"], v_ref, atol=1e-8)
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-8)
    # Same method, same control: the step counts agree closely (rounding decides the rest).
    assert abs(cc.traj.n_steps - py.traj.n_steps) <= 0.02 * py.traj.n_steps + 2
    # Residuals computed in C in one call equal the Python evaluation at the same samples.
    for key in ("max_abs_holonomic", "max_abs_holonomic_rate"):
        assert cc.metrics[key] < 1e-8 and py.metrics[key] < 1e-8


def test_example1_loose_tolerance_same_step_sequence(tmp_path):
    # Where the error estimate is far above rounding the two step sequences coincide (the
    # first step's error is at rounding level, so the second step size differs ~1e-6).
    text = EX01.replace("rtol: 1e-12, atol: 1e-14", "rtol: 1e-6, atol: 1e-8")
    py, cc = both(text, tmp_path)
    assert py.traj.n_steps == cc.traj.n_steps
    steps_py = np.array([t for t, _ in py.traj.steps])
    steps_cc = np.array([t for t, _ in cc.traj.steps])
    np.testing.assert_allclose(steps_cc, steps_py, rtol=1e-5)
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-9)


def test_example4a_closed_form_eq58_on_both_backends(tmp_path):
    py, cc = both(EX04A, tmp_path)
    a, b, c, p, r = 0.3, -0.2, 0.4, 1.1, 0.7
    k = p * math.sqrt(1 + c**2)
    for sim in (py, cc):
        t = sim.data["t"]
        x = k / r * (np.arcsinh(r * t + c) - np.arcsinh(c)) + a
        y = k / r * (np.sqrt(1 + (r * t + c) ** 2) - math.sqrt(1 + c**2)) + b
        np.testing.assert_allclose(sim.data["q"], np.column_stack([x, y, r * t + c]),
                                   atol=1e-9)
        energy = 0.5 * (p**2 + (c * p) ** 2 + r**2)
        np.testing.assert_allclose(sim.data["invariants"][:, 0], energy, rtol=1e-10)
        assert sim.metrics["max_abs_nonholonomic"] < 1e-9


@pytest.mark.parametrize("mass", ["unit", "diagonal", "dense"])
def test_chain_backends_agree(tmp_path, mass):
    # The three mass-matrix code paths of the C acceleration (identity, diagonal, dense).
    text = chain_spec(4, t_end=0.5, rtol=1e-10, atol=1e-12, samples=11, mass=mass)
    py, cc = both(text, tmp_path)
    assert py.traj.status == cc.traj.status == "ok"
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-8)
    np.testing.assert_allclose(cc.data["q_dot"], py.data["q_dot"], atol=1e-7)
    np.testing.assert_allclose(cc.data["holonomic"], py.data["holonomic"], atol=1e-8)


def test_rhs_and_terms_equal_python_evaluation(tmp_path):
    text = chain_spec(3, mass="dense")
    spec = load_spec_text(text, str(tmp_path / "s.yaml"))
    from cdyn.engine.dynamics import ConstrainedDynamics
    from cdyn.engine.formulations import FORMULATIONS
    from cdyn.engine.model import ConstrainedSystem
    from cdyn.engine.numeric import CompiledModel

    model = CompiledModel(ConstrainedSystem(spec))
    backend = compiled.build(model)
    f_c = backend.rhs_function(model.p)
    f_py = FORMULATIONS["standard"](ConstrainedDynamics(model, model.p)).rhs
    rng = np.random.default_rng(1)
    for _ in range(5):
        t, y = rng.uniform(0, 3), rng.normal(size=2 * model.n)
        np.testing.assert_allclose(f_c(t, y), f_py(t, y), rtol=1e-12, atol=1e-12)
        for a, b in zip(backend.terms(t, y[:model.n], y[model.n:], model.p),
                        model.dynamics(t, y[:model.n], y[model.n:], model.p), strict=True):
            np.testing.assert_allclose(a, np.asarray(b, dtype=float).reshape(a.shape),
                                       rtol=1e-14, atol=1e-14)


def test_redundant_constraints_take_the_svd_path_on_both(tmp_path):
    # The same constraint twice: K = A M^-1 A^T is singular, the SVD path must run.
    text = ("cdyn: 1\ncoordinates: [x, y]\nforces: [0, -1]\n"
            "constraints:\n  holonomic: [x**2 + y**2 - 1, 2*x**2 + 2*y**2 - 2]\n"
            "initial: {q: {x: 1, y: 0}, q_dot: {x: 0, y: 0}}\n"
            "simulate: {t_end: 2, rtol: 1e-10, atol: 1e-12}\noutput: {samples: 21}\n")
    py, cc = both(text, tmp_path)
    assert py.traj.status == cc.traj.status == "ok"
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-8)
    assert cc.metrics["max_abs_holonomic"] < 1e-7


def test_baumgarte_backends_agree(tmp_path):
    text = EX01.replace("simulate: {", "simulate: {formulation: baumgarte, "
                        "baumgarte: {alpha: 2, beta: 3}, ").replace("t_end: 40", "t_end: 10")
    py, cc = both(text, tmp_path)
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-8)
    assert cc.solver_info["baumgarte_alpha"] == 2.0


FAILING = {
    "blowup": ("forces: [2*x**3]", "initial: {q: {x: 1}, q_dot: {x: 1}}"),
    "nan": ("forces: [-sqrt(x)]", "initial: {q: {x: 1}, q_dot: {x: -1}}"),
}


def _shape(message: str) -> str:
    """A message with its numbers blanked (the times differ at the rounding level)."""
    return re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", message)


@pytest.mark.parametrize("case", sorted(FAILING))
def test_failures_are_reported_the_same_way(tmp_path, case):
    forces, initial = FAILING[case]
    text = f"cdyn: 1\ncoordinates: [x]\n{forces}\n{initial}\n" \
        "simulate: {t_end: 3, max_wall_time: 20, max_steps: 200000}\n"
    py, cc = both(text, tmp_path)
    assert py.traj.status == cc.traj.status == "failed"
    assert _shape(py.traj.message) == _shape(cc.traj.message), (py.traj.message,
                                                                cc.traj.message)
    assert cc.traj.t_last == pytest.approx(py.traj.t_last, rel=1e-3)
    assert np.all(np.isfinite(cc.data["q"]))
    assert cc.exit_code == py.exit_code == 3


def test_max_steps_and_wall_time_reported_the_same_way(tmp_path):
    text = EX01.replace("simulate: {t_end: 40,", "simulate: {max_steps: 25, t_end: 40,")
    py, cc = both(text, tmp_path)
    assert py.traj.n_steps == cc.traj.n_steps == 25
    assert _shape(py.traj.message) == _shape(cc.traj.message)
    assert "reached simulate.max_steps = 25" in cc.traj.message
    assert cc.traj.t_last == pytest.approx(py.traj.t_last, rel=1e-2)  # rounding-level h
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-9)
    text = EX01.replace("simulate: {t_end: 40,", "simulate: {max_wall_time: 1e-9, t_end: 40,")
    py, cc = both(text, tmp_path)
    assert _shape(py.traj.message) == _shape(cc.traj.message)
    assert "exceeded simulate.max_wall_time" in cc.traj.message


def test_cache_is_reused_and_cleared(tmp_path, monkeypatch):
    folder = tmp_path / "own-cache"
    monkeypatch.setenv("CDYN_CACHE_DIR", str(folder))
    monkeypatch.setattr(compiled, "_LOADED", {})
    text = chain_spec(5, t_end=0.1, samples=3)
    spec = load_spec_text(text, str(tmp_path / "c.yaml"))
    first = simulate(spec, RunRequest(backend="compiled")).solver_info
    assert first["backend_cache"] == "miss"
    assert len(compiled.cache_entries()) == 1
    monkeypatch.setattr(compiled, "_LOADED", {})  # as a new process would
    second = simulate(spec, RunRequest(backend="compiled")).solver_info
    assert second["backend_cache"] == "hit"
    assert second["backend_build_s"] < 0.5 * first["backend_build_s"]
    # --set changes a parameter value, not the model: the same build serves it.
    spec2 = load_spec_text(text.replace("g: 9.81", "g: 1.62"), str(tmp_path / "c.yaml"))
    assert simulate(spec2, RunRequest(backend="compiled")).solver_info["backend_cache"] == "hit"
    res = runner.invoke(app, ["cache", "info"])
    assert res.exit_code == 0 and str(folder) in res.output
    res = runner.invoke(app, ["cache", "clear"])
    assert res.exit_code == 0 and "removed" in res.output
    assert compiled.cache_entries() == []


def test_auto_falls_back_to_python_and_says_why(tmp_path, monkeypatch):
    spec = load_spec_text(EX01.replace("t_end: 40", "t_end: 1"), str(tmp_path / "s.yaml"))
    sim = simulate(spec, RunRequest(formulation="projection"))
    assert sim.solver_info["backend"] == "python"
    assert "projection" in sim.solver_info["backend_note"]
    sim = simulate(spec, RunRequest(method="Radau"))
    assert sim.solver_info["backend"] == "python"
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("CDYN_CACHE_DIR", str(tmp_path / "empty"))
    sim = simulate(spec, RunRequest())
    assert sim.solver_info["backend"] == "python"
    assert "no C compiler" in sim.solver_info["backend_note"]
    with pytest.raises(SpecError, match="compiled backend cannot run this"):
        simulate(spec, RunRequest(backend="compiled"))


def test_backend_option_is_validated_and_recorded(tmp_path):
    text = EX01.replace("simulate: {", "simulate: {backend: compiled, ").replace(
        "t_end: 40", "t_end: 1")
    spec_path = tmp_path / "s.yaml"
    spec_path.write_text(text)
    out = tmp_path / "o.h5"
    res = runner.invoke(app, ["run", str(spec_path), "-o", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(out, "r") as f:
        assert f["solver"].attrs["backend"] == "compiled"
    res = runner.invoke(app, ["run", str(spec_path), "--formulation", "projection", "-o",
                              str(out)])
    assert res.exit_code == 2 and "simulate.backend" in res.output
    res = runner.invoke(app, ["run", str(spec_path), "--backend", "fast", "-o", str(out)])
    assert res.exit_code == 2 and "--backend" in res.output
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("backend: compiled", "backend: numba"))
    res = runner.invoke(app, ["check", str(bad)])
    assert res.exit_code == 2 and "simulate.backend" in res.output


def test_run_writes_same_file_layout_on_both_backends(tmp_path):
    spec = load_spec_text(EX01.replace("t_end: 40", "t_end: 2"), str(tmp_path / "s.yaml"))
    keys = []
    for backend in ("python", "compiled"):
        out = tmp_path / f"{backend}.h5"
        assert run(spec, out, RunRequest(backend=backend), progress=False).status == "ok"
        with h5py.File(out, "r") as f:
            names = []
            f.visit(names.append)
            keys.append((sorted(names), sorted(f["solver"].attrs)))
    assert keys[0] == keys[1]
