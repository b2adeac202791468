"""`cdyn run` against independent references.

Every expectation here is computed without cdyn: closed-form solutions printed in the
paper and re-derived by hand (Example 4A, Eq. 58), the paper's reduced equation (24)
integrated directly with scipy (Example 1), conservation laws, and hand-solved initial data.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.contract.formulations import FORMULATION_RECORDS
from cdyn.engine.contract.methods import METHODS
from cdyn.engine.run.backends import COMPILED, PYTHON
from cdyn.engine.run.simulate import RunRequest, run
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.cases import EX01, EX04A, PENDULUM
from tests.helpers import CDYN, PAPER_SPECS, hang_limit, read_result, write_spec
from tests.reference.solutions import ref_ex01

runner = CliRunner()


def test_example4a_matches_closed_form_eq58(tmp_path):
    result = run(load_spec(write_spec(tmp_path, EX04A)), tmp_path / "out.h5", progress=False)
    assert result.status == "ok"
    d = read_result(tmp_path / "out.h5")
    a, b, c, p, r = 0.3, -0.2, 0.4, 1.1, 0.7
    t = d["t"]
    k = p * math.sqrt(1 + c**2)
    x = k / r * (np.arcsinh(r * t + c) - np.arcsinh(c)) + a
    y = k / r * (np.sqrt(1 + (r * t + c) ** 2) - math.sqrt(1 + c**2)) + b
    z = r * t + c
    expected = np.column_stack([x, y, z])
    np.testing.assert_allclose(d["q"], expected, rtol=0, atol=1e-9)
    x_dot = k / np.sqrt(1 + (r * t + c) ** 2)
    np.testing.assert_allclose(d["q_dot"][:, 0], x_dot, atol=1e-10)
    # The constraint and the energy (1/2)(p^2 + (cp)^2 + r^2) are conserved.
    assert d["metrics"]["max_abs_nonholonomic"] < 1e-9
    energy = 0.5 * (p**2 + (c * p) ** 2 + r**2)
    np.testing.assert_allclose(d["invariants"]["E"], energy, rtol=1e-10)




@pytest.mark.parametrize("formulation", list(FORMULATION_RECORDS))
def test_example1_full_system_matches_reduced_equation_24(tmp_path, formulation):
    out = tmp_path / "out.h5"
    result = run(load_spec(write_spec(tmp_path, EX01)), out, RunRequest(formulation=formulation),
                 progress=False)
    assert result.status == "ok", result.message
    d = read_result(out)
    q_ref, v_ref = ref_ex01(d["t"])
    # Initial data solved from the constraint: x1 = c2^2/2, x1_dot = g + c2 c4 (Eq. 14).
    assert d["q"][0, 0] == pytest.approx(0.125, abs=1e-15)
    assert d["q_dot"][0, 0] == pytest.approx(1.25, abs=1e-15)
    np.testing.assert_allclose(d["q"], q_ref, atol=1e-7)
    np.testing.assert_allclose(d["q_dot"], v_ref, atol=1e-7)
    assert d["attrs"]["status"] == "ok"
    assert d["solver"]["formulation"] == formulation


def test_example1_fig2_constraint_velocity_drifts_far_less(tmp_path):
    """Paper Fig. 2b vs 2c: at the paper's tolerances the standard formulation's
    holonomic residual grows far above the tolerance; constraint-velocity keeps it orders
    of magnitude smaller. Measured at t_end = 400 (shortened from 2000): standard 1.9e-11,
    constraint-velocity CV400 (at t_end = 2000: 5.2e-10 vs 5.4e-12)."""
    spec_text = EX01.replace("t_end: 40, rtol: 1e-12", "t_end: 400, rtol: 2.5e-13")
    spec = load_spec(write_spec(tmp_path, spec_text))
    drift = {}
    for formulation in ("standard", "constraint-velocity"):
        out = tmp_path / f"{formulation}.h5"
        res = run(spec, out, RunRequest(formulation=formulation), progress=False)
        assert res.status == "ok"
        drift[formulation] = read_result(out)["metrics"]["max_abs_holonomic"]
    print(drift)
    assert drift["standard"] > 30 * 2.5e-13  # far above the tolerance
    assert drift["constraint-velocity"] * 5 < drift["standard"]


@pytest.mark.slow
def test_example1_fig2_at_paper_settings(tmp_path):
    """The same at the paper's horizon t = 2000 (rtol 2.5e-13, atol 1e-14): measured
    standard 5.2e-10, constraint-velocity 5.4e-12 (ratio ~100)."""
    spec_text = EX01.replace("t_end: 40, rtol: 1e-12", "t_end: 2000, rtol: 2.5e-13")
    spec = load_spec(write_spec(tmp_path, spec_text))
    drift = {}
    for formulation in ("standard", "constraint-velocity"):
        out = tmp_path / f"{formulation}.h5"
        assert run(spec, out, RunRequest(formulation=formulation), progress=False).status == "ok"
        drift[formulation] = read_result(out)["metrics"]["max_abs_holonomic"]
    assert drift["standard"] > 1000 * 2.5e-13
    assert drift["constraint-velocity"] * 30 < drift["standard"]


def test_example5_energy_conserved_with_nonholonomic_constraint(tmp_path):
    text = """
cdyn: 1
coordinates: [x, y, z]
parameters: {a_x: 1, a_y: 2, a_z: 3, alpha: 2}
potential: (a_x*x**2 + a_y*y**2 + a_z*z**2)/2
constraints: {nonholonomic: ["y_dot - alpha*sin(z)*x_dot"]}
initial: {q: {x: 1, y: 0.5, z: 0.5}, q_dot: {x: 0.5, z: 0.5}}
simulate: {t_end: 30, rtol: 1e-12, atol: 1e-13}
"""
    out = tmp_path / "e5.h5"
    assert run(load_spec(write_spec(tmp_path, text)), out, progress=False).status == "ok"
    d = read_result(out)
    # E(0) = (p^2 + alpha^2 p^2 sin(c)^2 + r^2)/2 + V(a, b, c) (text after Eq. 89).
    p, r, c, alpha = 0.5, 0.5, 0.5, 2.0
    e0 = 0.5 * (p**2 + alpha**2 * p**2 * math.sin(c) ** 2 + r**2) + 0.5 * (1 + 2 * 0.25 + 3 * 0.25)
    assert d["invariants"]["energy"][0] == pytest.approx(e0, rel=1e-14)
    assert d["metrics"]["max_rel_drift_energy"] < 1e-9
    assert d["metrics"]["max_abs_nonholonomic"] < 1e-9


def test_example12_velocity_nonlinear_constraint_holds(tmp_path):
    text = """
cdyn: 1
coordinates: [x1, x2, x3]
parameters: {k1: 1, k2: 2, k3: 3, c1: 0.5, c2: 0.4, c3: 0.3}
forces: ["-k1*x1 - c1*x1_dot + x1**3", "-k2*x2 - c2*x2_dot + x1*x3", "-k3*x3 - c3*x3_dot + x3**3"]
constraints: {nonholonomic: ["x2_dot - (x3_dot**2 - x1_dot**2)/2"]}
initial: {q: {x1: 0.1, x2: 0.2, x3: -0.1}, q_dot: {x1: 0.1, x3: 0.2}}
simulate: {t_end: 20, rtol: 1e-11, atol: 1e-13}
"""
    out = tmp_path / "e12.h5"
    assert run(load_spec(write_spec(tmp_path, text)), out, progress=False).status == "ok"
    d = read_result(out)
    # x2_dot(0) = (r^2 - p^2)/2 solved from the constraint (text after Eq. 185).
    assert d["q_dot"][0, 1] == pytest.approx((0.2**2 - 0.1**2) / 2, abs=1e-15)
    assert d["metrics"]["max_abs_nonholonomic"] < 1e-9
    psi = d["q_dot"][:, 1] - (d["q_dot"][:, 2] ** 2 - d["q_dot"][:, 0] ** 2) / 2
    assert np.max(np.abs(psi)) < 1e-9


def test_redundant_constraint_matches_single(tmp_path):
    single = EX01
    double = EX01.replace("holonomic: [x1 - x2**2/2 - g*sin(t)]",
                          "holonomic: [x1 - x2**2/2 - g*sin(t), 2*x1 - x2**2 - 2*g*sin(t)]")
    outs = []
    for i, text in enumerate((single, double)):
        out = tmp_path / f"r{i}.h5"
        result = run(load_spec(write_spec(tmp_path, text, f"s{i}.yaml")), out, progress=False)
        assert result.status == "ok"
        outs.append(read_result(out))
    np.testing.assert_allclose(outs[1]["q"], outs[0]["q"], atol=1e-8)
    assert outs[1]["solver"]["rank_A_initial"] == 1
    assert outs[1]["solver"]["m"] == 2


def test_initial_data_projected_and_reported(tmp_path):
    text = EX01.replace("initial: {q: {x2: 0.5}, q_dot: {x2: 0.5}}",
                        "initial: {q: {x1: 0.2, x2: 0.5}, q_dot: {x1: 1.25, x2: 0.5}}")
    out = tmp_path / "p.h5"
    result = run(load_spec(write_spec(tmp_path, text)), out, progress=False)
    assert result.status == "ok"
    d = read_result(out)
    q0, v0 = d["q"][0], d["q_dot"][0]
    assert abs(q0[0] - q0[1] ** 2 / 2) < 1e-12  # on phi = 0
    assert abs(v0[0] - q0[1] * v0[1] - 1.0) < 1e-12  # on phi_dot = 0 (g cos 0 = 1)
    # Nearest point (identity metric) to (0.2, 0.5) on x1 = x2^2/2: Lagrange condition
    # (x1 - 0.2) = -lambda, (x2 - 0.5) = lambda x2 -> solve the scalar equation directly.
    from scipy.optimize import brentq

    x2 = brentq(lambda s: (s - 0.5) + s * (s**2 / 2 - 0.2), 0.0, 1.0)
    assert q0[1] == pytest.approx(x2, abs=1e-10)
    assert any("projected" in note for note in result.summary["initial"]["notes"])


def test_initial_data_check_refuses(tmp_path):
    text = EX01.replace("initial: {q: {x2: 0.5}, q_dot: {x2: 0.5}}",
                        "initial: {q: {x1: 0.2, x2: 0.5}, q_dot: {x1: 1.25, x2: 0.5}, "
                        "consistency: check}")
    path = write_spec(tmp_path, text)
    out = tmp_path / "never.h5"
    res = runner.invoke(app, ["run", str(path), "-o", str(out)])
    assert res.exit_code == 2
    assert "violates constraints.holonomic[0]: residual 7.500e-02" in res.output
    assert not out.exists()


def test_initial_branch_choice_by_guess(tmp_path):
    # Example 2 (Eq. 38): x2(0) = -1 +- sqrt(1 + 2 c1^2 + 2 c1) at t = 0.
    text = """
cdyn: 1
coordinates: [x1, x2]
parameters: {k1: 1, k2: 1, g: 0.2}
forces: [-k1*x1, -k2*x2]
constraints: {holonomic: ["x1**2 + x1 - x2**2/2 - x2 - g*sin(t)"]}
initial: {q: {x1: 0.5}, q_dot: {x1: 0.5}, guess: {x2: GUESS}}
simulate: {t_end: 1}
"""
    root = math.sqrt(1 + 2 * 0.25 + 2 * 0.5)
    for guess, expected in ((0.6, -1 + root), (-3.0, -1 - root)):
        spec = load_spec_text(text.replace("GUESS", str(guess)))
        out = tmp_path / "b.h5"
        result = run(spec, out, progress=False)
        d = read_result(out)
        assert d["q"][0, 1] == pytest.approx(expected, abs=1e-12)
        # Eq. (39) with the same sign: x2_dot = (c3 (2 c1 + 1) - g) / (x2 + 1).
        assert d["q_dot"][0, 1] == pytest.approx((0.5 * 2 - 0.2) / (expected + 1), abs=1e-12)
        assert any(f"from guess {guess:g}" in s for s in result.summary["initial"]["solved"])


def test_impossible_initial_data_is_a_clear_error(tmp_path):
    text = """
cdyn: 1
coordinates: [x1, x2]
constraints: {holonomic: ["x1**2 + x2**2 + 1"]}
"""
    res = runner.invoke(app, ["run", str(write_spec(tmp_path, text)), "-o",
                              str(tmp_path / "x.h5")])
    assert res.exit_code == 2
    assert "constraints.holonomic[0]" in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "x.h5").exists()


FAILING = {
    # q_ddot = 2 q^3 with q(0) = 1, q_dot(0) = 1: q = 1/(1 - t) blows up at t = 1.
    "blowup": ("forces: [2*x**3]", "initial: {q: {x: 1}, q_dot: {x: 1}}"),
    # x_ddot = -sqrt(x) from x = 1, x_dot = -1 reaches x < 0 before t = 1: NaN from sqrt.
    "nan": ("forces: [-sqrt(x)]", "initial: {q: {x: 1}, q_dot: {x: -1}}"),
}


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("case", sorted(FAILING))
def test_failures_are_reported_for_every_method(tmp_path, method, case):
    forces, initial = FAILING[case]
    text = f"cdyn: 1\ncoordinates: [x]\n{forces}\n{initial}\n" \
        "simulate: {t_end: 3, max_wall_time: 20, max_steps: 200000}\n"
    out = tmp_path / "f.h5"
    res = runner.invoke(app, ["run", str(write_spec(tmp_path, text)), "-o", str(out), "--method",
                              method, "--json"])
    assert res.exit_code == 3, res.output
    summary = json.loads(res.output)
    assert summary["status"] == "failed"
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "failed"
        assert f.attrs["message"]
        assert np.all(np.isfinite(f["q"][()]))  # only finite, accepted states are stored
        assert f["t"][-1] < 3


def test_hdf5_contract(tmp_path):
    text = EX01.replace("simulate: {t_end: 40, rtol: 1e-12, atol: 1e-14}",
                        "simulate: {t_end: 2, rtol: 1e-10, atol: 1e-12}\n"
                        "invariants: {I1: x1_dot}\n"
                        "output: {samples: 11, include: [q_ddot, constraint_force, "
                        "multipliers]}").replace("output: {samples: 401}\n", "")
    out = tmp_path / "c.h5"
    res = runner.invoke(app, ["run", str(write_spec(tmp_path, text)), "-o", str(out), "--set",
                              "k1=2", "--quiet"])
    assert res.exit_code == 0, res.output
    with h5py.File(out, "r") as f:
        a = f.attrs
        assert a["format"] == "cdyn.run" and a["format_version"] == 1
        assert a["status"] == "ok" and a["spec_name"] == "ex01_test"
        assert json.loads(a["parameters"]) == {"k1": 2.0, "k2": -1.0, "g": 1.0}
        assert "x1 - x2**2/2" in a["spec_text"]
        assert len(a["spec_sha256"]) == 64
        for key in ("cdyn_version", "numpy_version", "scipy_version", "sympy_version",
                    "h5py_version", "python_version", "message"):
            assert key in a
        assert f["t"].shape == (11,) and f["q"].shape == (11, 2) and f["q_dot"].shape == (11, 2)
        np.testing.assert_allclose(f["t"][()], np.linspace(0, 2, 11), atol=1e-15)
        assert list(f["q"].attrs["names"]) == ["x1", "x2"]
        assert list(f["q_dot"].attrs["names"]) == ["x1_dot", "x2_dot"]
        assert f["residuals/holonomic"].shape == (11, 1)
        assert f["residuals/holonomic_rate"].shape == (11, 1)
        assert "nonholonomic" not in f["residuals"]
        assert f["invariants/I1"].shape == (11,)
        for extra, shape in (("q_ddot", (11, 2)), ("constraint_force", (11, 2)),
                             ("multipliers", (11, 1))):
            assert f[extra].shape == shape
        m = f["metrics"].attrs
        for key in ("max_abs_holonomic", "max_abs_holonomic_rate", "final_abs_holonomic",
                    "final_abs_holonomic_rate", "max_rel_drift_I1"):
            assert key in m
        s = f["solver"].attrs
        for key in ("method", "formulation", "rtol", "atol", "nfev", "n_steps", "setup_s",
                    "integrate_s", "total_s"):
            assert key in s
        # The default formulation (auto) projects a constrained system, and says so.
        assert s["method"] == "DOP853" and s["formulation"] == "projection"
        assert s["formulation_requested"] == "auto"
        g = f["initial"]
        assert np.isnan(g["q_given"][0]) and g["q_given"][1] == 0.5
        assert g["q0"][0] == pytest.approx(0.125)
        # Multiplier check independent of the engine: M q_ddot = Q + A^T lam (M = I).
        x1, x2 = f["q"][()].T
        lam = f["multipliers"][()][:, 0]
        qdd = f["q_ddot"][()]
        np.testing.assert_allclose(qdd[:, 0], -2 * x1 + lam, atol=1e-12)
        np.testing.assert_allclose(qdd[:, 1], x2 - x2 * lam, atol=1e-12)
    # The folder holds the result and no temporary file.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.h5", "spec.yaml"]


def test_failed_write_keeps_earlier_result(tmp_path):
    path = write_spec(tmp_path, EX01.replace("t_end: 40", "t_end: 1"))
    out = tmp_path / "keep.h5"
    assert runner.invoke(app, ["run", str(path), "-o", str(out), "-q"]).exit_code == 0
    before = out.read_bytes()
    bad = write_spec(tmp_path, "cdyn: 1\ncoordinates: [x]\nforces: [undeclared]\n", "bad.yaml")
    res = runner.invoke(app, ["run", str(bad), "-o", str(out)])
    assert res.exit_code == 2 and "undeclared name 'undeclared'" in res.output
    assert out.read_bytes() == before


def test_bad_flags_are_bad_input(tmp_path):
    path = write_spec(tmp_path, EX01)
    for args, text in ((["--rtol", "-1"], "--rtol: must be a positive number"),
                       (["--method", "Euler"], "--method: unknown method 'Euler'"),
                       (["--formulation", "magic"], "--formulation: unknown formulation"),
                       (["--t-end", "-5"], "--t-end: must be greater than t_start"),
                       (["--set", "nope=1"], "--set nope: no parameter named 'nope'")):
        res = runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "z.h5"), *args])
        assert res.exit_code == 2, (args, res.output)
        assert text in res.output
    assert not (tmp_path / "z.h5").exists()


def test_auto_picks_implicit_method_for_stiff_problem(tmp_path):
    text = """
cdyn: 1
coordinates: [x, y]
parameters: {k: 1e6, c: 2000}
forces: ["-k*(x - y) - c*(x_dot - y_dot)", "-y + k*(x - y) + c*(x_dot - y_dot)"]
initial: {q: {x: 1, y: 1}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 10, method: auto, rtol: 1e-6, atol: 1e-9}
"""
    out = tmp_path / "s.h5"
    result = run(load_spec(write_spec(tmp_path, text)), out, progress=False)
    assert result.status == "ok"
    assert result.summary["solver"]["method"] == "Radau"
    assert any("auto: stiff" in n for n in result.summary["initial"]["notes"])




@pytest.mark.parametrize("formulation", list(FORMULATION_RECORDS))
def test_cartesian_pendulum_all_formulations(tmp_path, formulation):
    """A unit pendulum released horizontally: energy (1/2)|v|^2 + g y stays 0 and the
    string length stays 1. constraint-velocity must re-choose its dependent coordinate
    when the pendulum passes the bottom (x -> 0 makes x_dot a bad dependent velocity)."""
    out = tmp_path / "p.h5"
    result = run(load_spec(write_spec(tmp_path, PENDULUM)), out,
                 RunRequest(formulation=formulation), progress=False)
    assert result.status == "ok", result.message
    d = read_result(out)
    np.testing.assert_allclose(d["invariants"]["energy"], 0.0, atol=1e-7)
    np.testing.assert_allclose(np.hypot(d["q"][:, 0], d["q"][:, 1]), 1.0, atol=1e-7)
    # Lowest point reached with speed sqrt(2 g) (energy conservation, by hand).
    speed = np.hypot(d["q_dot"][:, 0], d["q_dot"][:, 1])
    assert speed.max() == pytest.approx(math.sqrt(2 * 9.81), rel=1e-4)
    if formulation == "constraint-velocity":
        assert d["solver"]["n_repartitions"] >= 1


def test_mass_matrix_losing_definiteness_fails_with_where(tmp_path):
    text = """
cdyn: 1
coordinates: [x, y]
mass: [1, "x"]
initial: {q: {x: 1, y: 0}, q_dot: {x: -1, y: 0}}
simulate: {t_end: 3}
"""
    out = tmp_path / "m.h5"
    res = runner.invoke(app, ["run", str(write_spec(tmp_path, text)), "-o", str(out)])
    assert res.exit_code == 3
    assert "mass matrix is not positive definite at t=" in res.output
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "failed"
        assert f["t"][-1] < 1.0  # x = 1 - t reaches 0 at t = 1


def test_max_steps_bounds_the_work(tmp_path):
    text = EX01.replace("simulate: {t_end: 40,", "simulate: {max_steps: 25, t_end: 40,")
    out = tmp_path / "s.h5"
    res = runner.invoke(app, ["run", str(write_spec(tmp_path, text)), "-o", str(out), "--json"])
    assert res.exit_code == 3
    summary = json.loads(res.output)
    assert "reached simulate.max_steps = 25" in summary["message"]
    assert summary["solver"]["n_steps"] == 25


@pytest.mark.parametrize("backend", [PYTHON, COMPILED])
@pytest.mark.parametrize("signame, code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_signal_stops_run_with_partial_result(tmp_path, signame, code, backend):
    import os
    import signal
    import subprocess
    import time

    # The compiled backend does ~10^6 steps/s here: a horizon that no backend finishes.
    text = EX01.replace("t_end: 40, rtol: 1e-12", "t_end: 1e9, rtol: 1e-13")
    spec = write_spec(tmp_path, text)
    out = tmp_path / "i.h5"
    import pty
    import select

    # stderr on a pseudo-terminal: the progress line (" t = ...") says that integration has
    # started, however long start-up and derivation take on a loaded machine (a fixed 3 s
    # wait signalled some runs during setup, which writes nothing by design).
    master, slave = pty.openpty()
    proc = subprocess.Popen([CDYN, "run", str(spec), "-o", str(out), "--backend",
                             backend], stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    seen, deadline = b"", time.monotonic() + 120
    try:
        while b" t = " not in seen:
            assert proc.poll() is None and time.monotonic() < deadline, seen
            if select.select([master], [], [], 0.2)[0]:
                seen += os.read(master, 4096)
        proc.send_signal(getattr(signal, signame))
        started = time.time()
        while proc.poll() is None and time.time() - started < 30:
            if select.select([master], [], [], 0.05)[0]:
                try:
                    seen += os.read(master, 4096)
                except OSError:
                    break
        proc.wait(timeout=30)
    finally:
        os.close(master)
    assert time.time() - started < hang_limit(5)
    assert proc.returncode == code, seen.decode(errors="replace")[-500:]
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted"
        assert f"interrupted by {signame}" in f.attrs["message"]
        assert len(f["t"]) >= 1
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".cdyn-tmp")] == []
    del os


@pytest.mark.parametrize("path", sorted((PAPER_SPECS).glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_spec_runs(tmp_path, path):
    """Each paper spec checks and integrates (over a shortened horizon) to status ok."""
    spec = load_spec(path)
    t_end = spec.simulate.t_start + min(2.0, spec.simulate.t_end - spec.simulate.t_start)
    out = tmp_path / "o.h5"
    result = run(spec, out, RunRequest(t_end=t_end, rtol=1e-10, atol=1e-12), progress=False)
    assert result.status == "ok", result.message
    metrics = result.summary["metrics"]
    for key, value in metrics.items():
        if key.startswith("max_abs"):
            assert value < 1e-6, (key, value)


def test_output_sampling_every_and_times(tmp_path):
    for option, expected in (("every: 0.25", np.arange(0, 2.0001, 0.25)),
                             ("times: [0, 0.3, 1.7, 2]", np.array([0, 0.3, 1.7, 2.0]))):
        text = EX01.replace("t_end: 40", "t_end: 2").replace("output: {samples: 401}",
                                                            f"output: {{{option}}}")
        out = tmp_path / "o.h5"
        assert run(load_spec(write_spec(tmp_path, text)), out, progress=False).status == "ok"
        d = read_result(out)
        np.testing.assert_allclose(d["t"], expected, atol=1e-15)
        # Dense-output values agree with the reduced equation (24) at the same times.
        q_ref, _ = ref_ex01(np.asarray(expected, dtype=float))
        np.testing.assert_allclose(d["q"], q_ref, atol=1e-8)


def test_recovered_positions_fig2d(tmp_path):
    """Fig. 2d: x1 recomputed from phi = 0 with x2 from the run satisfies the constraint
    to rounding error and stays close to the reduced-equation reference."""
    text = EX01.replace("output: {samples: 401}", "output: {samples: 401, include: [q_recovered]}")
    out = tmp_path / "r.h5"
    result = run(load_spec(write_spec(tmp_path, text)), out,
                 RunRequest(formulation="constraint-velocity"), progress=False)
    assert result.status == "ok"
    with h5py.File(out, "r") as f:
        t, rec, q = f["t"][()], f["q_recovered"][()], f["q"][()]
    np.testing.assert_allclose(rec[:, 0], rec[:, 1] ** 2 / 2 + np.sin(t), atol=2e-15)
    np.testing.assert_array_equal(rec[:, 1], q[:, 1])
    q_ref, _ = ref_ex01(t)
    np.testing.assert_allclose(rec[:, 0], q_ref[:, 0], atol=1e-7)


def test_stray_temporary_of_a_killed_writer_is_cleaned(tmp_path):
    """A writer killed with -9 leaves .cdyn-tmp-<name>.<pid>.*; the next write removes it
    (its pid is gone) and the earlier result is untouched until the rename."""
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stray = tmp_path / f".cdyn-tmp-r.h5.{dead.pid}.abc.h5"
    stray.write_bytes(b"half-written")
    path = write_spec(tmp_path, EX01.replace("t_end: 40", "t_end: 1"))
    assert runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "r.h5"), "-q"]).exit_code == 0
    assert not stray.exists()
    with h5py.File(tmp_path / "r.h5", "r") as f:
        assert f.attrs["status"] == "ok"


def test_explicit_method_on_stiff_spring_is_flagged_stiff_bound(tmp_path):
    """Two masses joined by a spring 1e6 times stiffer than the slow mode:
    Radau needs far fewer steps than DOP853, and DOP853 is reported
    stiff-bound instead of silently taking thousands of steps. Measured: DOP853 5345 steps
    (indicator ~1.07 of its stability boundary), Radau 103."""
    text = """
cdyn: 1
coordinates: [x, y]
parameters: {k: 1e6, c: 2000}
forces: ["-k*(x - y) - c*(x_dot - y_dot)", "-y + k*(x - y) + c*(x_dot - y_dot)"]
initial: {q: {x: 1, y: 1}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 10, rtol: 1e-6, atol: 1e-9}
"""
    spec = load_spec(write_spec(tmp_path, text))
    steps = {}
    for method in ("DOP853", "Radau"):
        result = run(spec, tmp_path / f"{method}.h5", RunRequest(method=method), progress=False)
        assert result.status == "ok"
        steps[method] = result.summary["solver"]["n_steps"]
        if method == "DOP853":
            assert result.summary["solver"]["stiff_bound"]
            assert any("stiff-bound" in note for note in result.summary["initial"]["notes"])
        else:
            assert not result.summary["solver"]["stiff_bound"]
            # compiled Radau: column-wise differences in C (no callback into Python)
            assert result.summary["solver"]["jacobian"] in ("analytic", "finite differences")
    assert steps["DOP853"] > 20 * steps["Radau"]
