"""`cdyn fit` against synthetic data made here by an independent integrator.

The data of a damped pendulum theta'' = -(g/l) sin theta - c theta' - k theta are made by
scipy's solve_ivp (DOP853, tight tolerances) with known c, k and Gaussian noise of known
sigma from a fixed seed; the expected standard errors are the linearised ones,
sigma sqrt(diag((J^T J)^-1)), with J by central differences of that same independent
integrator (not cdyn's sensitivities).
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cdyn
from tests.helpers import cli, write_spec

G, L, C_TRUE, K_TRUE, SIGMA = 9.81, 1.0, 0.3, 1.5, 0.01
T = np.linspace(0.0, 6.0, 61)

#: The spec starts the fit away from the truth (c = 0.5, k = 2).
SPEC = f"""
cdyn: 1
name: damped_pendulum
coordinates: [theta]
parameters: {{g: {G}, l: {L}, c: 0.5, k: 2.0}}
mass: [[1]]
definitions: {{s: sin(theta)}}
forces: [-(g/l)*s - c*theta_dot - k*theta]
initial: {{q: {{theta: 1.0}}, q_dot: {{theta: 0}}}}
simulate: {{t_end: 6, rtol: 1e-10, atol: 1e-12}}
output: {{samples: 61}}
"""

#: An undamped oscillator m x'' = -k x: its motion x0 cos(sqrt(k/m) t) sees only k/m.
UNDAMPED = """
cdyn: 1
name: undamped
coordinates: [x]
parameters: {m: 1.0, k: 4.0}
mass: [[m]]
forces: [-k*x]
initial: {q: {x: 1}, q_dot: {x: 0}}
simulate: {t_end: 5, rtol: 1e-11, atol: 1e-12}
"""


def reference(c: float, k: float, t: np.ndarray = T) -> np.ndarray:
    """theta(t) of the damped pendulum by solve_ivp (independent of cdyn)."""
    def f(_, y):
        return [y[1], -(G / L) * np.sin(y[0]) - c * y[1] - k * y[0]]

    sol = solve_ivp(f, (0.0, float(t[-1])), [1.0, 0.0], t_eval=t, method="DOP853",
                    rtol=1e-12, atol=1e-13)
    return sol.y[0]


def write_csv(path, t, columns: dict) -> None:
    names = list(columns)
    rows = ["t," + ",".join(names)]
    for i, ti in enumerate(t):
        cells = ["" if np.isnan(columns[n][i]) else repr(float(columns[n][i]))
                 for n in names]
        rows.append(f"{float(ti)!r}," + ",".join(cells))
    path.write_text("\n".join(rows) + "\n")


def noisy(seed: int) -> np.ndarray:
    return reference(C_TRUE, K_TRUE) + SIGMA * np.random.default_rng(seed).normal(
        size=T.size)


def linearised_standard_errors() -> np.ndarray:
    """sigma sqrt(diag((J^T J)^-1)) at the truth, J by central differences."""
    h = 1e-6
    J = np.column_stack([
        (reference(C_TRUE + h, K_TRUE) - reference(C_TRUE - h, K_TRUE)) / (2 * h),
        (reference(C_TRUE, K_TRUE + h) - reference(C_TRUE, K_TRUE - h)) / (2 * h)])
    return SIGMA * np.sqrt(np.diag(np.linalg.inv(J.T @ J)))


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory):
    return write_spec(tmp_path_factory.mktemp("fit"), SPEC)


@pytest.mark.parametrize("given_sigma", [True, False])
def test_estimates_lie_within_three_standard_errors_of_the_truth(tmp_path, spec_path,
                                                                 given_sigma):
    data = tmp_path / "data.csv"
    write_csv(data, T, {"theta": noisy(1)})
    found = cdyn.fit(spec_path, data, "c,k", sigma={"theta": SIGMA} if given_sigma
                     else None, bounds={"c": (0.0, 10.0)})
    assert found.converged and found.identifiable
    for name, truth in (("c", C_TRUE), ("k", K_TRUE)):
        assert abs(found.estimates[name] - truth) < 3 * found.standard_errors[name], name
    # the standard errors are the linearised ones (estimated sigma: within its spread)
    expected = linearised_standard_errors()
    got = np.array([found.standard_errors["c"], found.standard_errors["k"]])
    assert np.allclose(got, expected, rtol=0.02 if given_sigma else 0.3)
    assert found.residual_rms["theta"] == pytest.approx(SIGMA, rel=0.3)
    assert -1 <= found.correlation[0][1] <= 1 and found.correlation[0][0] == 1.0


@pytest.mark.slow
def test_standard_errors_match_the_spread_of_fifty_refits(tmp_path, spec_path):
    estimates = []
    for seed in range(50):
        data = tmp_path / f"data{seed}.csv"
        write_csv(data, T, {"theta": noisy(100 + seed)})
        found = cdyn.fit(spec_path, data, "c,k", sigma={"theta": SIGMA})
        assert found.converged
        estimates.append([found.estimates["c"], found.estimates["k"]])
    spread = np.std(np.array(estimates), axis=0, ddof=1)
    got = np.array([found.standard_errors["c"], found.standard_errors["k"]])
    assert np.all(np.abs(got / spread - 1) < 0.3), (got, spread)


def test_the_undamped_oscillator_fitted_for_m_and_k_is_not_identifiable(tmp_path):
    spec = write_spec(tmp_path, UNDAMPED)
    t = np.linspace(0, 5, 51)
    rng = np.random.default_rng(3)
    # truth m = 2, k = 5 (k/m = 2.5): x = cos(sqrt(2.5) t)
    write_csv(tmp_path / "x.csv", t, {"x": np.cos(np.sqrt(2.5) * t)
                                      + 0.001 * rng.normal(size=t.size)})
    # Along the valley k/m = 2.5 the data give no direction: where an iteration walks
    # there depends on the last digits of the Jacobian (the compiled and Python backends'
    # sensitivities agree to ~1e-8 and take different walks), and an unbounded one may
    # reach m <= 0, where M is not positive definite. m is bounded away from 0.
    res = cli("fit", spec, "--data", tmp_path / "x.csv", "--free", "m,k", "--json",
              "--bound", "m=0.1:100")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc) == {"estimates", "standard_errors", "correlation", "residual_rms",
                        "identifiable", "converged"}
    assert doc["identifiable"] is False
    assert doc["estimates"]["k"] / doc["estimates"]["m"] == pytest.approx(2.5, rel=1e-3)
    assert doc["standard_errors"] == {"m": None, "k": None}
    assert "warning: not identifiable: the data see only the combination k/m" in \
        res.stderr


def test_a_definition_column_with_missing_values_and_the_outputs(tmp_path, spec_path):
    s = np.sin(reference(C_TRUE, K_TRUE))
    s[::7] = np.nan  # missing values are left out
    write_csv(tmp_path / "s.csv", T, {"s": s})
    out, fitted = tmp_path / "fit.h5", tmp_path / "fitted.yaml"
    res = cli("fit", spec_path, "--data", tmp_path / "s.csv", "--free", "c,k",
              "--sigma", "s=1e-6", "-o", out, "--write-spec", fitted, "--starts", "2")
    assert res.exit_code == 0, res.output
    assert "2 start(s)" in res.stdout
    spec = cdyn.load(fitted)
    assert spec.parameter_values["c"] == pytest.approx(C_TRUE, rel=1e-6)
    assert spec.parameter_values["k"] == pytest.approx(K_TRUE, rel=1e-6)
    assert "# fitted by cdyn fit: standard error" in fitted.read_text()
    with h5py.File(out) as f:
        assert f.attrs["fit"] == "cdyn fit"
        assert [c.decode() for c in f["fit/columns"][()]] == ["s"]
        assert np.nanmax(np.abs(f["fit/residuals"][()])) < 1e-6
    assert cli("plot", out, "-o", tmp_path / "fit.png").exit_code == 0
    assert (tmp_path / "fit.png").stat().st_size > 0


def test_a_run_result_is_data(tmp_path, spec_path):
    run = tmp_path / "truth.h5"
    assert cli("run", spec_path, "--set", f"c={C_TRUE}", "--set", f"k={K_TRUE}", "-o",
               run, "-q").exit_code == 0
    found = cdyn.fit(spec_path, run, ["c", "k"], sigma={"theta": 1e-6, "theta_dot": 1e-6})
    assert found.estimates["c"] == pytest.approx(C_TRUE, rel=1e-6)
    assert found.estimates["k"] == pytest.approx(K_TRUE, rel=1e-6)


@pytest.mark.parametrize("text, message", [
    ("t,theta,phi\n0,1,2\n", "unknown column 'phi'"),
    ("t,theta\n0,1\n0.2,0.9\n0.1,0.8\n", "column 't', line 4: t = 0.1 does not increase"),
    ("t,theta\n0,1\n7,0.5\n", "column 't', line 3: t = 7 is outside the spec's span"),
    ("t,theta\n0,1\nnan,0.5\n", "column 't', line 3: t is missing (NaN)"),
    ("t,theta\n0,1\n0.5,abc\n", "column 'theta', line 3: 'abc' is no number"),
])
def test_bad_data_is_refused_naming_the_column_and_the_row(tmp_path, spec_path, text,
                                                           message):
    data = tmp_path / "bad.csv"
    data.write_text(text)
    res = cli("fit", spec_path, "--data", data, "--free", "c,k")
    assert res.exit_code == 2
    assert message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_bad_options_are_refused(tmp_path, spec_path):
    data = tmp_path / "d.csv"
    write_csv(data, T, {"theta": noisy(1)})
    for args, message in ((["--free", "zeta"], "'zeta' is no parameter"),
                          (["--free", "c", "--bound", "k=0:1"], "'k' is not fitted"),
                          (["--free", "c", "--bound", "c=2:1"], "is not below"),
                          (["--free", "c", "--sigma", "x=1"], "'x' is no column"),
                          (["--free", "c", "--bound", "c=0"], "expected NAME=LOW:HIGH")):
        res = cli("fit", spec_path, "--data", data, *args)
        assert res.exit_code == 2 and message in res.stderr, (args, res.output)


def test_a_free_parameter_in_a_given_initial_value_is_refused(tmp_path):
    text = SPEC.replace("q: {{theta: 1.0}}".replace("{{", "{").replace("}}", "}"),
                        "q: {theta: c + 0.5}")
    assert text != SPEC
    spec = write_spec(tmp_path, text)
    data = tmp_path / "d.csv"
    write_csv(data, T, {"theta": noisy(1)})
    res = cli("fit", spec, "--data", data, "--free", "c,k")
    assert res.exit_code == 2 and "initial.q.theta depend on the fitted" in res.stderr
