"""Growth exponents of drift (engine/run/drift.py: long horizons report drift growth
rates). Expectations are closed-form power laws, and for a real run an independent
window-maxima fit of the stored residuals."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from cdyn.engine.run.drift import GrowthFit
from cdyn.engine.run.simulate import RunRequest, run
from cdyn.engine.spec.document import load_spec
from tests.helpers import STIFF_SPECS
from tests.reference.solutions import loglog_slope


@pytest.mark.parametrize("k", [0.5, 1.0, 1.5, 2.0, 3.0])
def test_power_law_exponent_is_recovered(k):
    t = np.linspace(0.0, 2000.0, 20001)
    rng = np.random.default_rng(1)
    # An oscillating residual whose envelope is 1e-12 t^k (sign changes and zeros included).
    v = 1e-12 * t**k * np.sin(7.3 * t) * (1 + 0.1 * rng.standard_normal(len(t)))
    fit = GrowthFit(t[0], t[-1])
    fit.update(t, v)
    assert abs(fit.exponent() - k) < 0.05


def test_blocks_give_the_same_fit_as_one_block():
    t = np.linspace(5.0, 105.0, 7001)
    v = np.column_stack([(t - 5.0) ** 1.5 * np.cos(t), 1e-3 * np.sin(t)])
    whole = GrowthFit(t[0], t[-1])
    whole.update(t, v)
    blocks = GrowthFit(t[0], t[-1])
    for a in range(0, len(t), 999):
        blocks.update(t[a:a + 999], v[a:a + 999])
    assert blocks.exponent() == pytest.approx(whole.exponent(), abs=1e-12)


def test_drift_of_an_invariant_is_measured_from_its_first_value():
    t = np.linspace(0.0, 100.0, 5001)
    E = 3.0 + 1e-9 * t**2  # constant part must not count
    fit = GrowthFit(t[0], t[-1], from_first=True)
    fit.update(t, E)
    assert abs(fit.exponent() - 2.0) < 0.02


def test_no_fit_for_zero_or_too_few_samples():
    t = np.linspace(0.0, 10.0, 101)
    zero = GrowthFit(0.0, 10.0)
    zero.update(t, np.zeros_like(t))
    assert zero.exponent() is None
    few = GrowthFit(0.0, 10.0)
    few.update(t[[0, -1]], np.ones(2))
    assert few.exponent() is None


def test_run_reports_growth_exponents_that_match_the_stored_residuals(tmp_path):
    """Example 1 to t = 2000 (standard): the run's growth_exponent_holonomic agrees with
    an independent fit of |phi| from the written file (window maxima, t >= 20)."""
    out = tmp_path / "long.h5"
    # The standard formulation by name: the default (auto) projects and has no drift to fit.
    run(load_spec(STIFF_SPECS / "long_horizon_ex01.yaml"), out,
        RunRequest(formulation="standard"), progress=False)
    with h5py.File(out, "r") as f:
        t = f["t"][()]
        phi = f["residuals/holonomic"][:, 0]
        metrics = dict(f["metrics"].attrs)
    k_run = float(metrics["growth_exponent_holonomic"])
    # The documented definition, written out: running max of |phi| at 41 log-spaced times
    # over the last two decades of the horizon, least-squares slope in log-log.
    knots = t[0] + (t[-1] - t[0]) * np.logspace(-2, 0, 41)
    envelope = np.maximum.accumulate(np.abs(phi))[np.searchsorted(t, knots, "right") - 1]
    k_ref = np.polyfit(np.log(knots - t[0]), np.log(envelope), 1)[0]
    assert k_run == pytest.approx(k_ref, abs=1e-9)
    # And roughly the window-maxima slope (tests/reference/solutions.py).
    assert abs(k_run - loglog_slope(t, phi, t0=20.0)) < 0.4
    assert 1.0 < k_run < 2.5  # the shadow equation's superlinear growth (paper, Sec. 2)
    assert "growth_exponent_drift_E" in metrics
