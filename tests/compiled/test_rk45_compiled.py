"""RK45 (Dormand-Prince 5(4)) in C (csrc/uk_rk45.c) against closed forms and scipy's RK45.

The C driver follows scipy's RK45 (tableau, error norm, step control, dense output); each
backend is compared with the closed form, never with the other bit for bit, and the step
counts with scipy's own (solve_ivp on the same equation written out by hand).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.cases import EX01
from tests.helpers import STIFF_SPECS
from tests.reference.solutions import ref_ex01, ref_slider_crank

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

#: A damped oscillator x'' = -k x - c x' (closed form below); 2001 samples over ~40 steps
#: exercise the dense output between steps.
OSCILLATOR = """
cdyn: 1
name: oscillator
coordinates: [x]
parameters: {k: 4, c: 0.2}
forces: ["-k*x - c*x_dot"]
initial: {q: {x: 1}, q_dot: {x: 0}}
simulate: {t_end: 20, method: RK45, rtol: 1e-8, atol: 1e-10}
output: {samples: 2001}
"""


def oscillator_closed_form(t, k=4.0, c=0.2):
    """x(t) of x'' + c x' + k x = 0 with x(0) = 1, x'(0) = 0 (underdamped)."""
    wd = math.sqrt(k - c * c / 4)
    return np.exp(-c * t / 2) * (np.cos(wd * t) + c / (2 * wd) * np.sin(wd * t))


def run(text_or_name, backend, tmp_path=None, **request):
    if tmp_path is not None:
        spec = load_spec_text(text_or_name, str(tmp_path / "spec.yaml"))
    else:
        spec = load_spec(STIFF_SPECS / f"{text_or_name}.yaml", {})
    s = simulate(spec, RunRequest(backend=backend, **request))
    assert s.solver_info["backend"] == backend, s.solver_info["backend_note"]
    assert s.solver_info["method"] == "RK45"
    return s


def test_rk45_compiled_matches_closed_form_and_scipy_step_count(tmp_path):
    cc = run(OSCILLATOR, "compiled", tmp_path)
    py = run(OSCILLATOR, "python", tmp_path)
    x_ref = oscillator_closed_form(np.asarray(cc.data["t"]))
    for s in (cc, py):
        assert s.traj.status == "ok", s.traj.message
        # rtol 1e-8: the global error is a small multiple of it (dense output included)
        assert np.abs(np.asarray(s.data["q"])[:, 0] - x_ref).max() < 1e-6
    # scipy's RK45 on the same equation, written out here: its accepted steps
    sol = solve_ivp(lambda t, y: [y[1], -4 * y[0] - 0.2 * y[1]], (0, 20), [1.0, 0.0],
                    method="RK45", rtol=1e-8, atol=1e-10)
    steps = len(sol.t) - 1
    assert abs(cc.traj.n_steps - steps) <= 0.02 * steps + 2
    assert abs(cc.traj.nfev - sol.nfev) <= 0.03 * sol.nfev + 14


def test_rk45_is_what_method_rk45_runs_by_default(tmp_path):
    """`method: RK45` with `backend: auto` runs compiled (it fell back to Python before)."""
    spec = load_spec_text(OSCILLATOR, str(tmp_path / "spec.yaml"))
    s = simulate(spec, RunRequest())
    assert s.solver_info["backend"] == "compiled"
    assert s.solver_info["method"] == "RK45"


@pytest.mark.parametrize("formulation", ["standard", "projection", "baumgarte",
                                         "constraint-velocity"])
def test_rk45_compiled_on_a_constrained_example(formulation, tmp_path):
    """Example 1 (one holonomic constraint, time-dependent) in every compiled formulation,
    against the paper's reduced equation (24)."""
    cc = run(EX01, "compiled", tmp_path, method="RK45", formulation=formulation,
             rtol=1e-10, atol=1e-12, t_end=10.0)
    assert cc.traj.status == "ok", cc.traj.message
    t = np.asarray(cc.data["t"])
    q_ref, qd_ref = ref_ex01(t)
    # measured 3e-10 ... 2.2e-9 on either backend
    assert np.abs(np.asarray(cc.data["q"]) - q_ref).max() < 2e-8
    assert np.abs(np.asarray(cc.data["q_dot"]) - qd_ref).max() < 2e-8


def test_rk45_compiled_on_a_dependent_set_matches_the_closed_form():
    s = run("redundant_slider_crank", "compiled", method="RK45")
    assert s.traj.status == "ok", s.traj.message
    t = np.asarray(s.data["t"])
    q_ref, qd_ref = ref_slider_crank(t)
    assert np.abs(np.asarray(s.data["q"]) - q_ref).max() < 1e-8
    assert np.abs(np.asarray(s.data["q_dot"]) - qd_ref).max() < 1e-7


def test_rk45_compiled_stiff_spring_is_flagged_stiff_bound():
    """An explicit method on a stiff spring steps at its stability boundary (|h lambda| ~
    3.3 for RK45): the stiffness check reads the C driver's step log."""
    s = run("stiff_spring", "compiled", method="RK45", t_end=2.0)
    assert s.traj.status == "ok", s.traj.message
    assert s.solver_info["stiff_bound"] is True
    assert s.solver_info["stiffness_indicator"] > 0.6
