"""What the work-precision study measures as work: the stepping time apart from the fixed
per-run cost, every repeat's timings and their spread, and the count axes.

Timings are not compared across machines: the tests hold only what holds by construction
(the stepping is timed inside the integration, so it is at most the whole integration
time; the overhead is their difference) and counts derived by hand. The one ordering test
(stepping time grows with the steps) is marked slow and loose.
"""

from __future__ import annotations

import dataclasses
import json
import math

import h5py
import numpy as np
import pytest

from cdyn.engine.analysis import workprecision as wp
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec
from tests.helpers import WORKPRECISION_SPECS, cli, cli_code_out, write_spec

EX04 = WORKPRECISION_SPECS / "ex04a_closed_form.yaml"
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")
BACKENDS = [pytest.param("compiled", marks=needs_cc), "python"]


def ex04_on(backend: str):
    """Example 4A with ``simulate.backend`` set (the study runs on the spec's backend)."""
    spec = load_spec(EX04)
    return dataclasses.replace(spec, simulate=dataclasses.replace(spec.simulate,
                                                                  backend=backend))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", ["DOP853", "RK45", "Radau"])
def test_stepping_time_lies_inside_the_integration_time(backend, method):
    """stepping_s is measured inside integrate_s's interval: 0 < stepping_s <= integrate_s,
    and the recorded overhead is exactly their difference (so it is never negative)."""
    spec = load_spec(EX04)
    sim = simulate(spec, RunRequest(method=method, rtol=1e-8, atol=1e-8, backend=backend,
                                    formulation="standard"))
    info = sim.solver_info
    assert info["backend"] == backend and sim.traj.status == "ok"
    assert 0.0 < info["stepping_s"] <= info["integrate_s"]
    assert info["integrate_overhead_s"] == info["integrate_s"] - info["stepping_s"]
    assert info["integrate_overhead_s"] >= 0.0


@needs_cc
def test_a_checkpointed_run_adds_up_the_stepping_of_its_segments(tmp_path):
    """Segments are separate driver calls: their stepping times are summed, still inside
    the integration time."""
    out = tmp_path / "r.h5"
    code, text = cli_code_out("run", EX04, "-o", out, "--json", "--checkpoint-every", "2.5",
                              "--method", "DOP853", "--formulation", "standard")
    assert code == 0, text
    solver = json.loads(text)["solver"]
    assert 0.0 < solver["stepping_s"] <= solver["integrate_s"]
    with h5py.File(out, "r") as f:
        s = f["solver"].attrs
        assert s["stepping_s"] == solver["stepping_s"]
        assert s["integrate_overhead_s"] == pytest.approx(s["integrate_s"] - s["stepping_s"])


def test_spread_is_numpys_linear_percentiles():
    """By hand: 1..5 has quartiles 2 and 4; three values 1, 2, 4 have q1 = 1.5 (halfway
    from 1 to 2) and q3 = 3 (halfway from 2 to 4)."""
    assert wp.Spread.of([5, 1, 4, 2, 3]) == wp.Spread(1.0, 2.0, 3.0, 4.0, 5.0)
    assert wp.Spread.of([4.0, 1.0, 2.0]) == wp.Spread(1.0, 1.5, 2.0, 3.0, 4.0)
    assert all(math.isnan(v) for v in vars(wp.Spread.of([])).values())


@pytest.mark.parametrize("backend", BACKENDS)
def test_each_point_keeps_its_repeats_and_reports_their_spread(backend):
    rows, _ = wp.study(ex04_on(backend), ["DOP853"], ["standard"], [1e-5, 1e-9], repeat=3)
    for r in rows:
        assert len(r.stepping_runs_s) == len(r.integrate_runs_s) == 3
        for step, whole in zip(r.stepping_runs_s, r.integrate_runs_s, strict=True):
            assert 0.0 < step <= whole
        assert r.stepping_s == float(np.median(r.stepping_runs_s))
        assert r.integrate_s == float(np.median(r.integrate_runs_s))
        assert r.overhead_s == float(np.median(np.subtract(r.integrate_runs_s,
                                                           r.stepping_runs_s)))
        assert r.overhead_s >= 0.0
        s = r.spread("stepping")
        assert s.min == min(r.stepping_runs_s) and s.max == max(r.stepping_runs_s)
        assert s.min <= s.q1 <= s.median <= s.q3 <= s.max
        assert r.work("stepping") == s and r.work("integrate") == r.spread("integrate")


@pytest.mark.parametrize("backend", BACKENDS)
def test_count_axes_are_the_runs_exact_counts(backend):
    """DOP853 without a rejected step costs 12 evaluations a step (11 new stages and the
    end), 3 more for the dense output of a step that holds a sample (every step here: 1001
    samples over 10 s, steps of 0.3 s and more), and 2 to start (f(t0) and the initial step
    size probe): nfev = 15 steps + 2, on both backends alike."""
    rows, _ = wp.study(ex04_on(backend), ["DOP853"], ["standard"], [1e-4, 1e-8], repeat=1,
                       warmup=False)
    for r in rows:
        assert r.work("nfev") == wp.Spread(*[float(r.nfev)] * 5)
        assert r.work("steps") == wp.Spread(*[float(r.n_steps)] * 5)
        assert r.nfev == 15 * r.n_steps + 2, (r.rtol, r.n_steps, r.nfev)
    assert [r.n_steps for r in rows] == sorted(r.n_steps for r in rows)


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_samples_time_the_steps_without_dense_output(backend):
    """With samples = 2 (t0 and t_end, where the last step ends) no step needs DOP853's 3
    dense-output stages: nfev = 12 steps + 2, the same steps as with 1001 samples, and the
    error is still measured at t_end."""
    spec = ex04_on(backend)
    dense, = wp.study(spec, ["DOP853"], ["standard"], [1e-8], warmup=False)[0]
    bare, = wp.study(spec, ["DOP853"], ["standard"], [1e-8], warmup=False, samples=2)[0]
    assert bare.n_steps == dense.n_steps and bare.nfev == 12 * bare.n_steps + 2
    assert bare.error == dense.error  # the same steps end at the same state at t_end


def test_samples_below_two_are_refused():
    code, out = cli_code_out("workprecision", EX04, "--samples", "1")
    assert code == 2 and "--samples: must be at least 2" in out, out


def test_table_file_holds_every_run_and_the_spread(tmp_path):
    out, png = tmp_path / "wp.h5", tmp_path / "wp.svg"
    res = cli("workprecision", EX04, "--methods", "DOP853", "--formulations", "standard",
              "--tolerances", "1e-5,1e-8", "--repeat", "2", "--work", "nfev", "-o", out,
              "--plot", png)
    assert res.exit_code == 0, res.output
    assert "median of 2 run(s)" in res.output and "step ms" in res.output
    with h5py.File(out, "r") as f:
        g = f["rows"]
        runs = g["stepping_runs_s"][()]
        assert runs.shape == (2, 2) and g["integrate_runs_s"].shape == (2, 2)
        assert np.all(runs > 0) and np.all(runs <= g["integrate_runs_s"][()])
        np.testing.assert_array_equal(g["stepping_s_min"][()], runs.min(axis=1))
        np.testing.assert_array_equal(g["stepping_s_max"][()], runs.max(axis=1))
        np.testing.assert_allclose(g["stepping_s"][()], runs.mean(axis=1))  # 2 runs
        assert np.all(g["overhead_s"][()] >= 0)
    assert b"right-hand-side evaluations" in png.read_bytes()  # the axis says what it is


@pytest.mark.parametrize("flags, message", [
    (["--work", "flops"], "--work: must be one of stepping, integrate, nfev, steps"),
    (["--plot", "wp.jpg"], "--plot: wp.jpg: expected a file name ending in .png"),
])
def test_bad_work_or_plot_flag_is_refused_before_any_run(tmp_path, flags, message):
    code, out = cli_code_out("workprecision", EX04, *flags)
    assert code == 2 and message in out, out


def test_spec_work_axis_is_checked_and_used(tmp_path):
    text = EX04.read_text()
    bad = write_spec(tmp_path, text.replace("  repeat: 3", "  repeat: 1\n  work: flops"),
                     "bad.yaml")
    code, out = cli_code_out("check", bad)
    work_line = text.splitlines().index("  repeat: 3") + 2  # 1-based, below `repeat`
    assert code == 2, out
    assert f":{work_line}: workprecision.work: must be stepping, integrate, nfev, steps" \
        in out, out
    good = write_spec(tmp_path, text.replace("  repeat: 3", "  repeat: 1\n  work: steps"),
                      "good.yaml")
    assert load_spec(good).workprecision["work"] == "steps"
    png = tmp_path / "wp.png"
    code, out = cli_code_out("workprecision", good, "--methods", "DOP853", "--formulations",
                             "standard", "--tolerances", "1e-6", "--plot", png)
    assert code == 0, out
    assert b"accepted steps" in png.read_bytes()


@pytest.mark.slow
@needs_cc
def test_stepping_axis_separates_the_tolerances_where_the_whole_time_does_not():
    """Example 4A, DOP853 compiled: 5 steps at rtol 1e-4, 27 at 1e-12. The fastest of 9
    runs is taken (the one least disturbed by other load): the stepping time grows with the
    steps (loosely: by a fifth at least; ~1.7x measured), and by more than the whole time,
    whose fixed part does not grow."""
    spec = load_spec(EX04)
    rows, _ = wp.study(spec, ["DOP853"], ["standard"], [1e-4, 1e-12], repeat=9)
    loose, tight = rows
    assert (loose.n_steps, tight.n_steps) == (5, 27)
    step_ratio = tight.spread("stepping").min / loose.spread("stepping").min
    whole_ratio = tight.spread("integrate").min / loose.spread("integrate").min
    assert step_ratio > 1.2, step_ratio
    assert step_ratio > whole_ratio, (step_ratio, whole_ratio)
