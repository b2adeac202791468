"""The compiled backend (cdyn.engine.compiled) against the Python backend and closed forms.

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
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.compiled import cache, library
from cdyn.engine.compiled.build import build
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.errors import SpecError
from cdyn.engine.run.simulate import RunRequest, run, simulate
from cdyn.engine.spec.document import load_spec_text
from tests.benchmarks.chain import chain_spec
from tests.cases import EX01, EX04A, PENDULUM
from tests.helpers import ROOT, STIFF_SPECS
from tests.reference.solutions import ref_ex01

runner = CliRunner()
pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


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
    q_ref, v_ref = ref_ex01(cc.data["t"])
    for sim in (py, cc):
        np.testing.assert_allclose(sim.data["q"], q_ref, atol=1e-8)
        np.testing.assert_allclose(sim.data["q_dot"], v_ref, atol=1e-8)
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-8)
    # Same method, same control: the step counts agree closely (rounding decides the rest).
    assert abs(cc.traj.n_steps - py.traj.n_steps) <= 0.02 * py.traj.n_steps + 2
    # Residuals computed in C in one call equal the Python evaluation at the same samples.
    for key in ("max_abs_holonomic", "max_abs_holonomic_rate"):
        assert cc.metrics[key] < 1e-8 and py.metrics[key] < 1e-8


def test_example1_loose_tolerance_both_backends_within_tolerance_of_closed_form(tmp_path):
    # At a loose tolerance each backend is checked against the reduced equation (an
    # independent reference), not against the other: the two codes order their floating-
    # point operations differently, so their step sequences may part at the rounding level.
    text = EX01.replace("rtol: 1e-12, atol: 1e-14", "rtol: 1e-6, atol: 1e-8")
    py, cc = both(text, tmp_path)
    assert py.traj.status == cc.traj.status == "ok"
    q_ref, v_ref = ref_ex01(cc.data["t"])
    scale = 1.0 + np.abs(q_ref).max() + np.abs(v_ref).max()
    for sim in (py, cc):
        # global error a modest multiple of rtol over the 40 time units
        np.testing.assert_allclose(sim.data["q"], q_ref, atol=1e3 * 1e-6 * scale)
        np.testing.assert_allclose(sim.data["q_dot"], v_ref, atol=1e3 * 1e-6 * scale)
    # Same method, same step-size control: the step counts agree within a margin.
    assert abs(cc.traj.n_steps - py.traj.n_steps) <= 0.2 * py.traj.n_steps
    assert len(cc.traj.steps) == cc.traj.n_steps and len(py.traj.steps) == py.traj.n_steps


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
    from cdyn.engine.formulations import FORMULATIONS
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.dynamics import ConstrainedDynamics
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    model = LambdifiedModel(ConstrainedSystem(spec))
    backend = build(model)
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
    # The same constraint twice: K = A M^-1 A^T is singular, the C SVD path must run. (A run
    # that starts rank-deficient goes to the Python backend for its rank calibration, so the
    # C right-hand side is compared directly, at states on and off the constraint.)
    text = ("cdyn: 1\ncoordinates: [x, y]\nforces: [0, -1]\n"
            "constraints:\n  holonomic: [x**2 + y**2 - 1, 2*x**2 + 2*y**2 - 2]\n"
            "initial: {q: {x: 1, y: 0}, q_dot: {x: 0, y: 0}}\n"
            "simulate: {t_end: 2, rtol: 1e-10, atol: 1e-12}\noutput: {samples: 21}\n")
    from cdyn.engine.formulations import FORMULATIONS
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.dynamics import ConstrainedDynamics
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    spec = load_spec_text(text, str(tmp_path / "s.yaml"))
    model = LambdifiedModel(ConstrainedSystem(spec))
    f_c = build(model).rhs_function(model.p)
    f_py = FORMULATIONS["standard"](ConstrainedDynamics(model, model.p)).rhs
    rng = np.random.default_rng(3)
    for angle in rng.uniform(0, 2 * np.pi, size=4):
        for radius in (1.0, 1.1):
            y = np.array([radius * np.cos(angle), radius * np.sin(angle),
                          -np.sin(angle), np.cos(angle)])
            np.testing.assert_allclose(f_c(0.0, y), f_py(0.0, y), rtol=1e-10, atol=1e-10)
    # On a circle of radius 1, q_ddot is the centripetal + tangential-gravity acceleration.
    y = np.array([1.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(f_c(0.0, y)[2:], [-1.0, -1.0], atol=1e-12)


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
    monkeypatch.setattr(library, "_LOADED", {})
    text = chain_spec(5, t_end=0.1, samples=3)
    spec = load_spec_text(text, str(tmp_path / "c.yaml"))
    first = simulate(spec, RunRequest(backend="compiled")).solver_info
    assert first["backend_cache"] == "miss"
    assert len(cache.cache_entries()) == 1
    monkeypatch.setattr(library, "_LOADED", {})  # as a new process would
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
    assert cache.cache_entries() == []


def test_auto_falls_back_to_python_and_says_why(tmp_path, monkeypatch):
    spec = load_spec_text(EX01.replace("t_end: 40", "t_end: 1"), str(tmp_path / "s.yaml"))
    # The projection formulation (the default for a constrained system) runs in C.
    sim = simulate(spec, RunRequest(formulation="projection"))
    assert sim.solver_info["backend"] == "compiled"
    sim = simulate(spec, RunRequest(method="BDF"))
    assert sim.solver_info["backend"] == "python"
    assert "BDF" in sim.solver_info["backend_note"]
    monkeypatch.setattr(library, "_LOADED", {})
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
    # BDF has no C driver: refused under backend: compiled, naming the field.
    res = runner.invoke(app, ["run", str(spec_path), "--method", "BDF", "-o", str(out)])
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


# --- Radau IIA in C (engine/csrc/uk_radau5.c) against scipy's Radau on the Python path ----
STIFF_SPRING = STIFF_SPECS / "stiff_spring.yaml"


TWO_MASS_SPRING = """
cdyn: 1
coordinates: [x, y]
parameters: {k: 1e6, c: 2000}
forces: ["-k*(x - y) - c*(x_dot - y_dot)", "-y + k*(x - y) + c*(x_dot - y_dot)"]
initial: {q: {x: 1, y: 1}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 10, rtol: 1e-6, atol: 1e-9}
output: {samples: 101}
"""


RADAU_PROBLEMS = {
    # name: (spec text, request, Jacobian used by both)
    "stiff_spring": (lambda: STIFF_SPRING.read_text(), {}, "analytic"),
    # unconstrained (m = 0, identity M): the row-pivoted LU is exercised from step 2 on
    "two_mass_spring": (lambda: TWO_MASS_SPRING, {}, "analytic"),
    "example1": (lambda: EX01.replace("t_end: 40", "t_end: 20"),
                 {"rtol": 1e-8, "atol": 1e-10}, "analytic"),
    "pendulum": (lambda: PENDULUM, {"rtol": 1e-8, "atol": 1e-10}, "analytic"),
    # n = 12 > 8 and Baumgarte's corrected b: finite differences on both paths
    "chain6_fd": (lambda: chain_spec(6, t_end=1.0, rtol=1e-8, atol=1e-10, samples=11), {},
                  "finite differences"),
    "example1_baumgarte_fd": (lambda: EX01.replace("t_end: 40", "t_end: 10"),
                              {"rtol": 1e-8, "atol": 1e-10, "formulation": "baumgarte"},
                              "finite differences"),
}


def radau_pair(text: str, tmp_path: Path, **request):
    return both(text, tmp_path, method="Radau", **request)


@pytest.mark.parametrize("name", sorted(RADAU_PROBLEMS))
def test_radau_compiled_and_scipy_radau_each_within_tolerance_of_a_tight_reference(
        tmp_path, name):
    make_text, request, jacobian = RADAU_PROBLEMS[name]
    text = make_text()
    py, cc = radau_pair(text, tmp_path, **request)
    assert py.traj.status == cc.traj.status == "ok", (py.traj.message, cc.traj.message)
    assert py.solver_info["method"] == cc.solver_info["method"] == "Radau"
    # the compiled Radau differentiates f in C (backends.COMPILED_RADAU_CALLBACK_JACOBIAN)
    assert py.traj.jacobian == jacobian and cc.traj.jacobian == "finite differences"
    np.testing.assert_array_equal(py.data["t"], cc.data["t"])
    # An independent reference: the compiled DOP853 at a much tighter tolerance.
    spec = load_spec_text(text, str(tmp_path / "ref.yaml"))
    ref = simulate(spec, RunRequest(backend="compiled", method="DOP853", rtol=1e-13,
                                    atol=1e-15, formulation=request.get("formulation",
                                                                        "standard")))
    scale = np.abs(ref.data["q"]).max() + np.abs(ref.data["q_dot"]).max()
    err_py = np.abs(py.data["q"] - ref.data["q"]).max()
    err_cc = np.abs(cc.data["q"] - ref.data["q"]).max()
    # Each is accurate to its tolerance (global error a modest multiple of rtol). The two
    # codes are not compared with each other: their Newton sums round differently, so
    # how close they come to each other depends on the machine's floating point.
    rtol = cc.solver_info["rtol"]
    assert err_cc <= 100 * rtol * scale and err_py <= 100 * rtol * scale, (err_py, err_cc)
    # Same method, same control: step counts within a margin of each other.
    assert abs(cc.traj.n_steps - py.traj.n_steps) <= 0.2 * py.traj.n_steps + 2
    assert abs(cc.traj.njev - py.traj.njev) <= 0.2 * py.traj.njev + 2
    assert cc.traj.nlu > 0 and cc.traj.nfev > cc.traj.n_steps


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-9])
def test_radau_step_counts_match_scipy_across_tolerances(tmp_path, rtol):
    text = STIFF_SPRING.read_text().replace("t_end: 20", "t_end: 5")
    py, cc = radau_pair(text, tmp_path, rtol=rtol, atol=rtol * 1e-3)
    assert py.traj.status == cc.traj.status == "ok"
    ratio = cc.traj.n_steps / py.traj.n_steps
    assert 0.7 <= ratio <= 1.3, (cc.traj.n_steps, py.traj.n_steps)
    # and a stiff problem stays cheap: far fewer steps than the explicit method needs
    spec = load_spec_text(text, str(tmp_path / "e.yaml"))
    explicit = simulate(spec, RunRequest(backend="compiled", method="DOP853", rtol=rtol,
                                         atol=rtol * 1e-3))
    assert cc.traj.n_steps * 3 < explicit.traj.n_steps


def test_radau_analytic_jacobian_in_c_equals_numeric_py(tmp_path):
    """Two independent derivations agree: the C Jacobian from differentiating the symbolic
    Eq. (5) (kept for this check; runs no longer build it) and the Python one
    that compiled Radau calls back, assembled from the derivatives of M, Q, A, b."""
    from cdyn.engine.formulations import FORMULATIONS
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.dynamics import ConstrainedDynamics
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    spec = load_spec_text(STIFF_SPRING.read_text(), str(tmp_path / "s.yaml"))
    model = LambdifiedModel(ConstrainedSystem(spec))
    backend = build(model, jacobian=True)
    assert backend.has_jacobian
    formulation = FORMULATIONS["standard"](ConstrainedDynamics(model, model.p))
    rng = np.random.default_rng(7)
    for _ in range(4):
        t, y = rng.uniform(0, 3), rng.normal(size=2 * model.n)
        J_py = formulation.jacobian(t, y)
        J_c = backend.jacobian(t, y, model.p)
        np.testing.assert_allclose(J_c, J_py, rtol=1e-12, atol=1e-9)
        # the finite-difference Jacobian in C agrees to its truncation error
        J_fd = backend.jacobian(t, y, model.p, analytic=False)
        np.testing.assert_allclose(J_fd, J_py, rtol=1e-5, atol=1e-5 * np.abs(J_py).max())


def test_radau_nonfinite_analytic_jacobian_falls_back_to_differences(tmp_path,
                                                                     monkeypatch):
    # x'' = -sqrt(x) from x = 0 moving right: f is finite, d f/d x = -1/(2 sqrt x) is -inf
    # at the start. The C Radau, when it calls back into the analytic Jacobian (not the
    # default), uses finite differences there, and says so.
    import cdyn.engine.run.backends as backends

    monkeypatch.setattr(backends, "COMPILED_RADAU_CALLBACK_JACOBIAN", True)
    text = ("cdyn: 1\ncoordinates: [x]\nforces: [-sqrt(x)]\n"
            "initial: {q: {x: 0}, q_dot: {x: 1}}\n"
            "simulate: {t_end: 1, rtol: 1e-8, atol: 1e-10}\noutput: {samples: 11}\n")
    spec = load_spec_text(text, str(tmp_path / "s.yaml"))
    cc = simulate(spec, RunRequest(backend="compiled", method="Radau"))
    assert cc.traj.status == "ok", cc.traj.message
    assert "finite differences at" in cc.traj.jacobian and "not finite" in cc.traj.jacobian
    ref = simulate(spec, RunRequest(backend="compiled", method="DOP853", rtol=1e-12,
                                    atol=1e-14))
    np.testing.assert_allclose(cc.data["q"], ref.data["q"], atol=1e-7)


@pytest.mark.parametrize("case", sorted(FAILING))
def test_radau_failures_are_reported_the_same_way(tmp_path, case):
    forces, initial = FAILING[case]
    text = f"cdyn: 1\ncoordinates: [x]\n{forces}\n{initial}\n" \
        "simulate: {t_end: 3, max_wall_time: 60, max_steps: 200000}\n"
    py, cc = radau_pair(text, tmp_path)
    assert py.traj.status == cc.traj.status == "failed"
    assert cc.traj.message.startswith("Radau failed at t=") or \
        cc.traj.message.startswith("stopped at t=")
    assert _shape(py.traj.message) == _shape(cc.traj.message), (py.traj.message,
                                                                cc.traj.message)
    assert cc.traj.t_last == pytest.approx(py.traj.t_last, rel=1e-3)
    assert np.all(np.isfinite(cc.data["q"]))
    assert cc.exit_code == py.exit_code == 3


def test_radau_max_steps_and_nonfinite_state_reported(tmp_path):
    text = STIFF_SPRING.read_text().replace("t_end: 20", "t_end: 20\n  max_steps: 30")
    py, cc = radau_pair(text, tmp_path)
    assert py.traj.n_steps == cc.traj.n_steps == 30
    assert py.traj.status == cc.traj.status == "failed"
    assert _shape(py.traj.message) == _shape(cc.traj.message)
    assert "reached simulate.max_steps = 30" in cc.traj.message
    # the same step sequence up to the Jacobians (differenced in C, analytic on Python):
    # measured 4e-6 apart after 30 steps
    assert cc.traj.t_last == pytest.approx(py.traj.t_last, rel=1e-4)
    assert cc.data["t"][-1] <= cc.traj.t_last
    text = STIFF_SPRING.read_text().replace("t_end: 20", "t_end: 20\n  max_wall_time: 1e-9")
    cc = simulate(load_spec_text(text, str(tmp_path / "w.yaml")),
                  RunRequest(backend="compiled", method="Radau"))
    assert cc.traj.status == "failed" and "exceeded simulate.max_wall_time" in cc.traj.message


def test_auto_picks_radau_and_runs_it_compiled(tmp_path):
    spec = load_spec_text(STIFF_SPRING.read_text(), str(STIFF_SPRING))
    sim = simulate(spec, RunRequest())
    assert sim.solver_info["method"] == "Radau"
    assert sim.solver_info["backend"] == "compiled"
    assert sim.traj.jacobian == "finite differences"  # in C, no callback into Python
    assert sim.traj.status == "ok"


def test_radau_lu_factorizations_solve_pivoted_systems(tmp_path):
    # The real and complex LU of uk_radau5.c against numpy, on matrices that need row
    # exchanges at several elimination steps (a first version applied the exchanges in the
    # wrong order and only failed when a late pivot moved an already-eliminated row).
    import ctypes

    spec = load_spec_text(TWO_MASS_SPRING, str(tmp_path / "s.yaml"))
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    lib = build(LambdifiedModel(ConstrainedSystem(spec))).lib
    lib.cdyn_lu_solve_test.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                       ctypes.c_int]
    rng = np.random.default_rng(11)
    for d in (2, 4, 7, 12):
        A = rng.normal(size=(d, d)) * np.logspace(0, 3, d)[rng.permutation(d)][:, None]
        b = rng.normal(size=d)
        x = np.ascontiguousarray(b.copy())
        LU = np.ascontiguousarray(A.copy())
        assert lib.cdyn_lu_solve_test(d, LU.ctypes.data, x.ctypes.data, 1) == 0
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)
    singular = np.zeros((3, 3))
    x = np.zeros(3)
    assert lib.cdyn_lu_solve_test(3, singular.ctypes.data, x.ctypes.data, 0) == -1


# --- constraint-velocity in C (engine/csrc/uk_cvel.c) against the Python formulation -----
EX05 = """
cdyn: 1
coordinates: [x, y, z]
parameters: {a_x: 1, a_y: 2, a_z: 3, alpha: 2}
potential: (a_x*x**2 + a_y*y**2 + a_z*z**2)/2
constraints: {nonholonomic: ["y_dot - alpha*sin(z)*x_dot"]}
initial: {q: {x: 1, y: 0.5, z: 0.5}, q_dot: {x: 0.5, z: 0.5}}
simulate: {t_end: 10, rtol: 1e-10, atol: 1e-12}
output: {samples: 101}
"""

CV_PROBLEMS = {
    "example1": lambda: EX01.replace("t_end: 40", "t_end: 20"),
    # the dependent coordinate is re-chosen each time the pendulum passes the bottom
    "pendulum_repartitions": lambda: PENDULUM,
    "example5_nonholonomic": lambda: EX05,
    "chain3_dense_mass": lambda: chain_spec(3, t_end=0.2, rtol=1e-10, atol=1e-12, samples=5,
                                            mass="dense"),
}


@pytest.mark.parametrize("name", sorted(CV_PROBLEMS))
def test_constraint_velocity_compiled_agrees_with_python(tmp_path, name):
    py, cc = both(CV_PROBLEMS[name](), tmp_path, formulation="constraint-velocity")
    assert py.traj.status == cc.traj.status == "ok", (py.traj.message, cc.traj.message)
    for key in ("dependent_velocities", "n_repartitions"):
        assert cc.solver_info[key] == py.solver_info[key], key
    assert cc.traj.n_restarts == py.traj.n_restarts
    assert abs(cc.traj.n_steps - py.traj.n_steps) <= 0.02 * py.traj.n_steps + 2
    np.testing.assert_array_equal(py.data["t"], cc.data["t"])
    rtol = cc.solver_info["rtol"]
    scale = 1.0 + np.abs(py.data["q"]).max() + np.abs(py.data["q_dot"]).max()
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e3 * rtol * scale)
    np.testing.assert_allclose(cc.data["q_dot"], py.data["q_dot"], atol=1e3 * rtol * scale)
    # The formulation's point: the velocity-level constraints hold to the Newton tolerance
    # of the dependent velocities (1e-15 relative), on both backends.
    keys = [k for k in ("max_abs_holonomic_rate", "max_abs_nonholonomic") if k in py.metrics]
    assert keys
    for sim in (py, cc):
        for key in keys:
            assert sim.metrics[key] <= 1e-14 * scale, (key, sim.metrics[key])
    if "max_abs_holonomic" in py.metrics:
        assert cc.metrics["max_abs_holonomic"] <= 10 * py.metrics["max_abs_holonomic"] + 1e-14


@pytest.mark.parametrize("name", ["example1", "pendulum_repartitions"])
def test_constraint_velocity_radau_compiled_agrees_with_python(tmp_path, name):
    text = CV_PROBLEMS[name]().replace("rtol: 1e-11, atol: 1e-12", "rtol: 1e-8, atol: 1e-10")
    text = text.replace("rtol: 1e-12, atol: 1e-14", "rtol: 1e-8, atol: 1e-10")
    py, cc = both(text, tmp_path, formulation="constraint-velocity", method="Radau")
    assert py.traj.status == cc.traj.status == "ok", (py.traj.message, cc.traj.message)
    assert py.traj.jacobian == cc.traj.jacobian == "finite differences"
    assert cc.traj.n_restarts == py.traj.n_restarts
    assert cc.solver_info["n_repartitions"] == py.solver_info["n_repartitions"]
    if name == "pendulum_repartitions":
        assert cc.traj.n_restarts >= 1
    assert 0.7 <= cc.traj.n_steps / py.traj.n_steps <= 1.3
    assert abs(cc.traj.njev - py.traj.njev) <= 0.2 * py.traj.njev + 2
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-6)
    np.testing.assert_allclose(cc.data["q_dot"], py.data["q_dot"], atol=1e-6)
    assert cc.metrics["max_abs_holonomic_rate"] <= 1e-13


def test_constraint_velocity_keeps_drift_far_below_standard_on_compiled(tmp_path):
    """Paper Fig. 2b vs 2c on the compiled backend (tests/test_run.py checks the Python
    path): at the paper's tolerance the constraint-velocity residual stays far smaller."""
    text = EX01.replace("t_end: 40, rtol: 1e-12", "t_end: 400, rtol: 2.5e-13")
    spec = load_spec_text(text, str(tmp_path / "s.yaml"))
    drift = {}
    for formulation in ("standard", "constraint-velocity"):
        sim = simulate(spec, RunRequest(backend="compiled", formulation=formulation))
        assert sim.traj.status == "ok" and sim.solver_info["backend"] == "compiled"
        drift[formulation] = sim.metrics["max_abs_holonomic"]
    assert drift["constraint-velocity"] * 30 < drift["standard"], drift


def test_constraint_velocity_failures_reported_the_same_way(tmp_path):
    text = EX01.replace("simulate: {t_end: 40,", "simulate: {max_steps: 25, t_end: 40,")
    py, cc = both(text, tmp_path, formulation="constraint-velocity")
    assert py.traj.n_steps == cc.traj.n_steps == 25
    assert _shape(py.traj.message) == _shape(cc.traj.message)
    np.testing.assert_allclose(cc.data["q"], py.data["q"], atol=1e-9)
    # a force that becomes NaN: x'' = -sqrt(x) on a line constraint y = x
    text = ("cdyn: 1\ncoordinates: [x, y]\nforces: [-sqrt(x), 0]\n"
            "constraints: {holonomic: [y - x]}\n"
            "initial: {q: {x: 1}, q_dot: {x: -1}}\n"
            "simulate: {t_end: 3, max_wall_time: 20}\n")
    py, cc = both(text, tmp_path, formulation="constraint-velocity")
    assert py.traj.status == cc.traj.status == "failed"
    assert _shape(py.traj.message) == _shape(cc.traj.message), (py.traj.message,
                                                                cc.traj.message)
    assert cc.traj.t_last == pytest.approx(py.traj.t_last, rel=1e-3)
    assert cc.exit_code == py.exit_code == 3


def test_auto_backend_choice_for_the_new_compiled_cases(tmp_path):
    spec = load_spec_text(EX01.replace("t_end: 40", "t_end: 1"), str(tmp_path / "s.yaml"))
    sim = simulate(spec, RunRequest(formulation="constraint-velocity"))
    assert sim.solver_info["backend"] == "compiled" and sim.traj.status == "ok"
    sim = simulate(spec, RunRequest(formulation="baumgarte", method="Radau"))
    assert sim.solver_info["backend"] == "compiled"
    assert sim.traj.jacobian == "finite differences"  # Baumgarte's b: no symbolic J
    sim = simulate(spec, RunRequest(formulation="constraint-velocity", method="Radau",
                                    rtol=1e-6, atol=1e-8))
    assert sim.solver_info["backend"] == "compiled"
    assert sim.traj.jacobian == "finite differences"  # as the Python formulation
    # BDF has no C path: Python, and the note says why; refused under backend: compiled
    sim = simulate(spec, RunRequest(formulation="constraint-velocity", method="BDF",
                                    rtol=1e-6, atol=1e-8))
    assert sim.solver_info["backend"] == "python"
    assert "BDF" in sim.solver_info["backend_note"]
    with pytest.raises(SpecError, match="compiled backend cannot run this"):
        simulate(spec, RunRequest(formulation="constraint-velocity", method="BDF",
                                  backend="compiled"))
    # The projection formulation runs in C with both compiled methods.
    for method in ("DOP853", "Radau"):
        sim = simulate(spec, RunRequest(formulation="projection", method=method))
        assert sim.solver_info["backend"] == "compiled" and sim.traj.status == "ok"


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
def test_compiled_constraint_velocity_keeps_a_degraded_set_that_is_still_the_best():
    """Regression: in Example 6D the rows of J grow with z_dot, so from
    |z_dot| > 5 on sigma_min(J_D) < 0.1 sigma_max(J) holds for the only possible set
    (x_dot, y_dot). The C driver handed back and restarted at every such step (38 times by
    t = 40). It now keeps the set (the threshold drops below the present ratio) and
    matches the closed form x = a, y = b, z = c + r t - t^2/2."""
    root = ROOT
    spec = load_spec_text((root / "specs/paper/ex06d_nonlinear_pair_holonomic.yaml")
                          .read_text())
    s = simulate(spec, RunRequest(method="DOP853", formulation="constraint-velocity",
                                  t_end=40.0, backend="compiled"))
    assert s.traj.status == "ok" and s.solver_info["backend"] == "compiled"
    assert s.traj.n_restarts == 0
    t, q = np.asarray(s.data["t"]), np.asarray(s.data["q"])
    z = 0.3 + 0.1 * t - t**2 / 2
    assert np.abs(q[:, 0] - 0.2).max() < 1e-12 and np.abs(q[:, 1] - 0.5).max() < 1e-12
    assert np.abs(q[:, 2] - z).max() < 1e-9 * 800


@pytest.mark.parametrize("path", [
    "specs/paper/ex01_nonautonomous_parabola.yaml", "specs/stiff/stiff_spring.yaml",
    "specs/paper/ex04a_free_particle_nonholonomic.yaml",
    "specs/figures/fig11_ex12_unconstrained.yaml",
    "specs/paper/ex06d_nonlinear_pair_holonomic.yaml",
    "chain3-dense",
])
def test_compiled_term_derivatives_equal_the_lambdified_ones(path):
    """Regression: the library's derivatives of M, Q, A, b (Radau's analytic
    Jacobian on the compiled backend, and what lets a warm run skip sympy) against
    lambdify of the same sympy list, at random states; m = 0 and a dense M included."""
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.spec.document import load_spec

    root = ROOT
    spec = load_spec_text(chain_spec(3, mass="dense")) if path == "chain3-dense" else \
        load_spec(root / path)
    model = LambdifiedModel(ConstrainedSystem(spec))
    backend = build(model)
    rng = np.random.default_rng(7)
    for _ in range(5):
        t, q, v = rng.normal(), rng.normal(size=model.n), rng.normal(size=model.n)
        expected = model.term_derivatives(t, q, v, model.p)
        got = backend.term_derivatives(t, q, v, model.p)
        assert len(got) == len(expected) == model.n + 4 + (2 * model.n if model.m else 0)
        for e, g in zip(expected, got, strict=True):
            np.testing.assert_allclose(g, np.asarray(e, dtype=float).reshape(g.shape),
                                       rtol=1e-14, atol=1e-14)
