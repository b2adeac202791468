"""A method added by one record: scipy's RK23, registered by tests/plugins/rk23.py.

Everything runs in subprocesses that import the plugin before cdyn, so the record never
enters this process (or the suite): the CLI and the Python API run RK23 (on the Python
backend: the record has no C entry, and the compiled backend says so), the solution
matches the harmonic oscillator's closed form, and the tests parametrized over the method
registry collect and pass RK23 cases when pytest loads the plugin.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from cdyn.engine.contract.methods import METHODS
from tests.helpers import ROOT, hang_limit, read_result, write_spec

#: x'' = -x from x = 1, x_dot = 0: x = cos t, x_dot = -sin t.
OSCILLATOR = """
cdyn: 1
name: oscillator
coordinates: [x]
forces: [-x]
initial: {q: {x: 1}, q_dot: {x: 0}}
simulate: {t_end: 10, rtol: 1e-7, atol: 1e-10}
output: {samples: 51}
"""
#: RK23's global error over 1.6 periods at rtol 1e-7 is ~1e-7 per unit time; a wrong
#: method (or a state reset that lost the step) misses the closed form by far more.
CLOSED_FORM_ATOL = 1e-5
PLUGIN = "tests.plugins.rk23"


def python(code: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter that imports the plugin first (cwd: the repository,
    so that ``tests`` is importable)."""
    return subprocess.run([sys.executable, "-c", f"import {PLUGIN}\n{code}", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=hang_limit(timeout))


def test_rk23_is_not_registered_in_this_process():
    assert "RK23" not in METHODS


def test_rk23_record_matches_scipy_and_its_stability_polynomial():
    res = python("import json\nfrom cdyn.engine.contract.methods import METHODS\n"
                 "r = METHODS['RK23']\n"
                 "print(json.dumps([r.order, r.error_order, r.stability_radius]))")
    assert res.returncode == 0, res.stderr
    order, error_order, radius = json.loads(res.stdout)
    import scipy.integrate

    assert (order, error_order) == (scipy.integrate.RK23.order,
                                    scipy.integrate.RK23.error_estimator_order)

    # The propagated third-order solution's stability function on the negative real axis,
    # R(-x) = 1 - x + x^2/2 - x^3/6: stable while |R| <= 1, up to the root of R(-x) = -1.
    def stability(x):
        return 1 - x + x**2 / 2 - x**3 / 6

    extent = brentq(lambda x: stability(x) + 1, 2.0, 3.0, xtol=1e-12)
    assert np.all(np.abs(stability(np.linspace(0, extent, 10001))) <= 1 + 1e-12)
    assert abs(stability(extent * (1 + 1e-6))) > 1
    assert radius == pytest.approx(extent, rel=1e-4)  # 2.5127


def test_cli_runs_rk23_on_python_within_tolerance_of_the_closed_form(tmp_path):
    spec = write_spec(tmp_path, OSCILLATOR)
    out = tmp_path / "o.h5"
    cli = "import sys\nfrom cdyn.cli.main import main\nsys.argv[0] = 'cdyn'\nmain()"
    res = python(cli, "run", str(spec), "--method", "RK23", "-o", str(out), "--json")
    assert res.returncode == 0, res.stdout + res.stderr
    solver = json.loads(res.stdout)["solver"]
    assert solver["method"] == "RK23" and solver["backend"] == "python"
    assert "method 'RK23' runs on the Python backend only" in solver["backend_note"]
    d = read_result(out)
    assert d["solver"]["method"] == "RK23"
    np.testing.assert_allclose(d["q"][:, 0], np.cos(d["t"]), rtol=0, atol=CLOSED_FORM_ATOL)
    np.testing.assert_allclose(d["q_dot"][:, 0], -np.sin(d["t"]), rtol=0,
                               atol=CLOSED_FORM_ATOL)
    # The compiled backend, asked for explicitly, refuses with the same reason (exit 2).
    res = python(cli, "run", str(spec), "--method", "RK23", "--backend", "compiled", "-o",
                 str(tmp_path / "c.h5"))
    assert res.returncode == 2, res.stdout + res.stderr
    assert "runs on the Python backend only" in res.stdout + res.stderr


def test_python_api_runs_rk23(tmp_path):
    spec = write_spec(tmp_path, OSCILLATOR)
    res = python("import json, sys\nimport cdyn\n"
                 "r = cdyn.run(sys.argv[1], method='RK23')\n"
                 "print(json.dumps({'status': r.status, 'method': r.solver['method'], "
                 "'t': r.t.tolist(), 'x': r.q[:, 0].tolist()}))", str(spec))
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    assert got["status"] == "ok" and got["method"] == "RK23"
    t, x = np.array(got["t"]), np.array(got["x"])
    assert len(t) == 51 and t[-1] == pytest.approx(10.0)
    np.testing.assert_allclose(x, np.cos(t), rtol=0, atol=CLOSED_FORM_ATOL)


#: Registry-parametrized tests that take the plugin's RK23: every method's failure report
#: (test_run.py) and the solver hooks and projection runs (test_solvers.py).
REGISTRY_TESTS = ("tests/run/test_run.py::test_failures_are_reported_for_every_method",
                  "tests/run/test_solvers.py")


@pytest.mark.slow  # 46 s at load 9 on 2 cores: RK23 near test_run's blow-up is 20 s of it
def test_registry_parametrized_tests_collect_and_pass_rk23():
    # One pytest process with the plugin, verbose: it collects the registry-parametrized
    # tests (RK23 among the methods), selects the RK23 cases and reports each one.
    res = subprocess.run([sys.executable, "-m", "pytest", "-p", PLUGIN, "-p",
                          "no:cacheprovider", "-v", "-k", "RK23", *REGISTRY_TESTS], cwd=ROOT,
                         capture_output=True, text=True, timeout=hang_limit(300))
    assert res.returncode == 0, res.stdout + res.stderr
    outcomes = dict(line.split()[:2] for line in res.stdout.splitlines()
                    if line.startswith("tests/") and "::" in line)
    for expected in ("test_run.py::test_failures_are_reported_for_every_method[blowup-RK23]",
                     "test_run.py::test_failures_are_reported_for_every_method[nan-RK23]",
                     "test_solvers.py::test_solver_class_is_cdyn_subclass_of_the_records_"
                     "scipy_class[RK23]",
                     "test_solvers.py::test_reset_state_writes_the_state_and_keeps_what_the_"
                     "solver_learnt[RK23]",
                     "test_solvers.py::test_projection_run_keeps_the_pendulum_on_its_circle"
                     "[RK23]"):
        assert outcomes.get(f"tests/run/{expected}") == "PASSED", (expected, outcomes)
    assert all(outcome == "PASSED" for outcome in outcomes.values()), outcomes
