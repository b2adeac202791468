"""cdyn's solver classes (engine/integrate/solvers.py) against the method records.

Parametrized over the records of cdyn.engine.contract.methods, so a registered record
(tests/plugins/rk23.py) runs here too. The hooks are checked on a harmonic oscillator
y' = (y1, -y0), whose derivative at any state is known by hand: a reset writes exactly the
state (and its derivative, or BDF's first difference) and keeps everything else the solver
learnt; a corrected state then re-enters a real run (the projection formulation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from cdyn.engine.contract.formulations import FORMULATION_RECORDS
from cdyn.engine.contract.methods import (
    METHODS,
    Method,
    Restart,
    correcting_methods,
    python_methods,
    register,
)
from cdyn.engine.formulations import FORMULATIONS
from cdyn.engine.integrate.methods import solver_class
from cdyn.engine.integrate.solvers import cdyn_solver
from cdyn.engine.run.simulate import RunRequest, run
from cdyn.engine.spec.document import load_spec
from tests.cases import PENDULUM
from tests.helpers import read_result, write_spec

#: Accepted steps before a state is reset (BDF has raised its order by then).
STEPS_BEFORE_RESET = 12


def oscillator(t, y):
    """y' = (y1, -y0): x'' = -x."""
    return np.array([y[1], -y[0]])


def started_solver(method: str):
    solver = solver_class(method)(oscillator, 0.0, np.array([1.0, 0.0]), 10.0, rtol=1e-8,
                                  atol=1e-10)
    for _ in range(STEPS_BEFORE_RESET):
        solver.step()
    assert solver.status == "running"
    return solver


def snapshot(solver) -> dict:
    """Every instance attribute: arrays copied (a hook may write them in place)."""
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(solver).items()}


@pytest.mark.parametrize("method", python_methods())
def test_solver_class_is_cdyn_subclass_of_the_records_scipy_class(method):
    record = METHODS[method]
    cls = solver_class(method)
    base = getattr(scipy.integrate, record.scipy_class)
    assert issubclass(cls, base) and cls is not base
    assert cls.RESTART is record.restart
    assert hasattr(cls, "reset_state") == record.takes_corrected_state
    if hasattr(base, "error_estimator_order"):  # scipy's Runge-Kutta methods state theirs
        assert (record.order, record.error_order) == (base.order, base.error_estimator_order)


@pytest.mark.parametrize("method", correcting_methods())
def test_reset_state_writes_the_state_and_keeps_what_the_solver_learnt(method):
    solver = started_solver(method)
    t = solver.t
    before = snapshot(solver)
    corrected = np.array([math.cos(t), -math.sin(t)])  # the exact state at t
    solver.reset_state(t, corrected, oscillator)
    after = vars(solver)
    written = set(type(solver).STATE)
    assert np.array_equal(after["y"], corrected)
    if "f" in written:  # the derivative at the corrected state, by hand
        assert np.array_equal(after["f"], [corrected[1], -corrected[0]])
    if "D" in written:  # BDF: the first difference is the state, the others kept
        assert np.array_equal(after["D"][0], corrected)
        assert np.array_equal(after["D"][1:], before["D"][1:])
    assert after.keys() == before.keys()
    for key in before.keys() - {"y", "f", "D"}:  # step size, order, Jacobian, LU, counters
        if isinstance(before[key], np.ndarray):
            assert np.array_equal(after[key], before[key], equal_nan=True), key
        else:
            assert after[key] is before[key], key
    solver.step()  # and it goes on from there
    assert solver.status in ("running", "finished") and np.all(np.isfinite(solver.y))


@pytest.mark.parametrize("method", correcting_methods())
def test_reset_state_at_another_time_is_refused(method):
    solver = started_solver(method)
    with pytest.raises(ValueError, match="only the state at the solver's own time"):
        solver.reset_state(solver.t / 2, solver.y, oscillator)


@pytest.mark.parametrize("scipy_class, restart", [
    # DOP853 has a class attribute D (dense output coefficients): a BDF reset would
    # overwrite its first row for every DOP853 solver; refused, D is no instance state.
    ("DOP853", Restart.RESYNC_DIFFERENCES),
    ("BDF", Restart.RESYNC),  # BDF keeps no derivative f
    ("LSODA", Restart.RESYNC),  # LSODA's state is inside Fortran
])
def test_a_restart_kind_that_does_not_fit_its_scipy_class_fails_at_construction(
        scipy_class, restart):
    cls = cdyn_solver(scipy_class, restart)
    with pytest.raises(TypeError, match="has no"):
        cls(oscillator, 0.0, np.array([1.0, 0.0]), 1.0)


@pytest.mark.parametrize("method", correcting_methods())
def test_projection_run_keeps_the_pendulum_on_its_circle(tmp_path, method):
    """The projection formulation resets the solver's state after every accepted step;
    the string length stays 1 and the energy (1/2)|v|^2 + g y stays 0."""
    spec = write_spec(tmp_path, PENDULUM.replace("t_end: 6, rtol: 1e-11, atol: 1e-12",
                                                 "t_end: 1, rtol: 1e-7, atol: 1e-9"))
    out = tmp_path / "p.h5"
    result = run(load_spec(spec), out, RunRequest(method=method, formulation="projection",
                                                  backend="python"), progress=False)
    assert result.status == "ok", result.message
    d = read_result(out)
    assert d["solver"]["method"] == method and d["solver"]["n_restarts"] == 0
    # Step ends are on the circle; the samples between them come from the dense output,
    # within ~rtol of it.
    np.testing.assert_allclose(np.hypot(d["q"][:, 0], d["q"][:, 1]), 1.0, atol=1e-6)
    energy = 0.5 * (d["q_dot"] ** 2).sum(axis=1) + 9.81 * d["q"][:, 1]
    np.testing.assert_allclose(energy, 0.0, atol=1e-5)  # ~rtol per second, 100 x margin


def test_register_refuses_a_taken_name():
    with pytest.raises(ValueError, match="already registered"):
        register(METHODS["DOP853"])
    assert list(METHODS).count("DOP853") == 1


def test_register_refuses_a_record_after_the_lists_were_derived():
    # This process imported cdyn: METHOD_NAMES and the integrate layer's tuples exist.
    late = Method("LATE", implicit=False, order=1, error_order=1, dense_output="none",
                  scipy_class="RK23", restart=Restart.RESYNC)
    with pytest.raises(RuntimeError, match="before importing the rest of cdyn"):
        register(late)
    assert "LATE" not in METHODS


def test_every_formulation_record_has_its_class():
    assert list(FORMULATIONS) == list(FORMULATION_RECORDS)
