"""Forward sensitivities (`--sensitivities`, `simulate.sensitivities`).

The references are independent of the engine: the closed-form solution of a damped
linear oscillator differentiated with sympy here, and central differences of two runs of
a Cartesian pendulum at p +- h (each an ordinary run without sensitivities).
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import sympy as sp

import cdyn
from cdyn.engine.compiled.toolchain import compiler
from tests.helpers import cli, write_spec

M_, C_, K_, X0, V0 = 1.0, 0.3, 4.0, 1.0, 0.5

OSCILLATOR = f"""
cdyn: 1
name: oscillator
coordinates: [x]
parameters: {{m: {M_}, c: {C_}, k: {K_}}}
mass: [[m]]
forces: [-c*x_dot - k*x]
initial: {{q: {{x: {X0}}}, q_dot: {{x: {V0}}}}}
simulate: {{t_end: 6, rtol: 1e-12, atol: 1e-13}}
output: {{samples: 61}}
"""

#: A damped Cartesian pendulum of length L: y0 is solved from x0 and the constraint, so
#: S(0) of L is nonzero (dy0/dL = L / y0).
PENDULUM = """
cdyn: 1
name: pendulum_sens
coordinates: [x, y]
parameters: {g: 9.81, L: 1.2, c: 0.2}
potential: g*y
forces: [-c*x_dot, -c*y_dot]
constraints: {holonomic: ["x**2 + y**2 - L**2"]}
initial: {q: {x: 0.8}, q_dot: {x: 0.3}, guess: {y: -1}}
simulate: {t_end: 3, rtol: 1e-12, atol: 1e-13}
output: {samples: 31}
"""


def _closed_form():
    """x(t; m, c, k, x0, v0) of the underdamped oscillator, and its symbols."""
    t, m, c, k, x0, v0 = sp.symbols("t m c k x0 v0", positive=True)
    w = sp.sqrt(k / m - c**2 / (4 * m**2))
    a = c / (2 * m)
    x = sp.exp(-a * t) * (x0 * sp.cos(w * t) + (v0 + a * x0) / w * sp.sin(w * t))
    return x, t, {"m": m, "c": c, "k": k, "x0": x0, "v0": v0}


def _rel(got, ref):
    return float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))


@pytest.mark.parametrize("name", ["c", "k"])
def test_oscillator_sensitivities_match_the_closed_form_derivatives(tmp_path, name):
    x, t, s = _closed_form()
    values = {s["m"]: M_, s["c"]: C_, s["k"]: K_, s["x0"]: X0, s["v0"]: V0}
    result = cdyn.run(write_spec(tmp_path, OSCILLATOR), output=False,
                      sensitivities=["c", "k"])
    dx = sp.diff(x, s[name])
    ref_q = sp.lambdify(t, dx.subs(values))(result.t)
    ref_v = sp.lambdify(t, sp.diff(dx, t).subs(values))(result.t)
    S = result.sensitivity(name)
    assert S.shape == (len(result.t), 2)
    assert _rel(S[:, 0], ref_q) < 1e-8
    assert _rel(S[:, 1], ref_v) < 1e-8


def test_initial_value_sensitivities_start_at_the_unit_vector(tmp_path):
    x, t, s = _closed_form()
    values = {s["m"]: M_, s["c"]: C_, s["k"]: K_, s["x0"]: X0, s["v0"]: V0}
    result = cdyn.run(write_spec(tmp_path, OSCILLATOR), output=False,
                      sensitivities="q0.x,q_dot0.x")
    for name, symbol in (("q0.x", s["x0"]), ("q_dot0.x", s["v0"])):
        ref = sp.lambdify(t, sp.diff(x, symbol).subs(values))(result.t)
        assert _rel(result.sensitivity(name)[:, 0], ref) < 1e-8


@pytest.mark.parametrize("formulation", ["projection", "standard", "baumgarte"])
def test_pendulum_sensitivities_match_central_differences_and_the_constraint(
        tmp_path, formulation):
    path = write_spec(tmp_path, PENDULUM)
    result = cdyn.run(path, output=False, sensitivities="L,c", formulation=formulation)
    q = result.q
    for name, value, h in (("L", 1.2, 1e-5), ("c", 0.2, 1e-5)):
        up, down = (cdyn.run(path, output=False, overrides={name: value + d},
                             formulation=formulation) for d in (h, -h))
        fd = np.hstack([up.q - down.q, up.q_dot - down.q_dot]) / (2 * h)
        S = result.sensitivity(name)
        assert _rel(S, fd) < 1e-6, name
        # phi = x^2 + y^2 - L^2: phi_q S_q + phi_L = 0 (phi_L = -2 L, 0 for c)
        phi_p = -2 * value if name == "L" else 0.0
        linearised = 2 * q[:, 0] * S[:, 0] + 2 * q[:, 1] * S[:, 1] + phi_p
        assert np.max(np.abs(linearised)) < 1e-8, name
    # y0 = -sqrt(L^2 - x0^2) is solved from the constraint: dy0/dL = L / y0
    y0 = result.q[0, 1]
    assert result.sensitivity("L")[0, 1] == pytest.approx(1.2 / y0, rel=1e-12)


def test_the_result_file_has_the_sensitivities_on_their_dimensions(tmp_path):
    path = write_spec(tmp_path, PENDULUM)
    out = tmp_path / "out.h5"
    res = cli("run", path, "-o", out, "--sensitivities", "L, c", "--quiet")
    assert res.exit_code == 0, res.output
    with h5py.File(out) as f:
        S = f["sensitivities"]
        assert S.shape == (31, 2, 4)
        assert [v.decode() for v in f["parameter"][()]] == ["L", "c"]
        assert [v.decode() for v in f["state"][()]] == ["x", "y", "x_dot", "y_dot"]
        assert [d[0].name for d in S.dims] == ["/t", "/parameter", "/state"]
        assert f["solver"].attrs["backend"] in ("python", "compiled")
    opened = cdyn.open_result(out)
    assert opened.sensitivity_names == ("L", "c")
    assert opened.sensitivity("c").shape == (31, 4)
    with pytest.raises(KeyError, match="no sensitivities of 'g'"):
        opened.sensitivity("g")
    figure = tmp_path / "s.png"
    assert cli("plot", out, "--option", "view=sensitivity", "-o", figure).exit_code == 0
    assert figure.stat().st_size > 0
    plain = tmp_path / "plain.h5"
    assert cli("run", path, "-o", plain, "-q").exit_code == 0
    res = cli("plot", plain, "--option", "view=sensitivity", "-o", figure)
    assert res.exit_code == 2 and "holds no sensitivities" in res.output
    xarray = pytest.importorskip("xarray")
    with xarray.open_dataset(out, engine="h5netcdf") as ds:
        assert ds["sensitivities"].dims == ("t", "parameter", "state")
        assert ds["sensitivities"].sel(parameter="c", state="y").shape == (31,)


def test_leaving_them_out_of_the_error_control_takes_no_more_steps(tmp_path):
    # Out of the control, S adds nothing to the error norm (scipy's RMS norm then
    # averages over more entries, so the run may take fewer steps than a plain one);
    # in the control, its errors are weighed as the state's.
    text = OSCILLATOR.replace("atol: 1e-13}", "atol: 1e-13, sensitivities: [c, k], "
                              "sensitivity_error_control: false}")
    loose = cdyn.run(write_spec(tmp_path, text), output=False)
    plain = cdyn.run(write_spec(tmp_path, OSCILLATOR, "plain.yaml"), output=False,
                     backend="python")
    controlled = cdyn.run(write_spec(tmp_path, OSCILLATOR, "c.yaml"), output=False,
                          sensitivities="c,k")
    assert loose.solver["n_steps"] <= plain.solver["n_steps"] <= \
        controlled.solver["n_steps"]
    assert loose.solver["sensitivity_error_control"] in (False, 0)
    # still a sensitivity: within the looser accuracy of an uncontrolled quantity
    x, t, s = _closed_form()
    values = {s["m"]: M_, s["c"]: C_, s["k"]: K_, s["x0"]: X0, s["v0"]: V0}
    ref = sp.lambdify(t, sp.diff(x, s["k"]).subs(values))(loose.t)
    assert _rel(loose.sensitivity("k")[:, 0], ref) < 1e-5


@pytest.mark.parametrize("extra, names, message", [
    ("", "zeta", "'zeta' is no parameter and no initial value"),
    ("", "q0.y", "'y' is no coordinate"),
    ("", "q0.nope", "is no coordinate"),
    ("events: [{name: cross, when: x, action: record}]\n", "c",
     "the spec has events"),
])
def test_bad_targets_and_events_are_refused(tmp_path, extra, names, message):
    path = write_spec(tmp_path, OSCILLATOR + extra)
    res = cli("run", path, "-o", tmp_path / "o.h5", "--sensitivities", names)
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert "--sensitivities" in res.output
    assert not (tmp_path / "o.h5").exists()


def test_a_solved_initial_value_and_constraint_velocity_are_refused(tmp_path):
    path = write_spec(tmp_path, PENDULUM)
    res = cli("run", path, "--sensitivities", "q0.y", "-o", tmp_path / "o.h5")
    assert res.exit_code == 2 and "initial.y is not given" in res.output
    res = cli("run", path, "--sensitivities", "L", "--formulation", "constraint-velocity",
              "-o", tmp_path / "o.h5")
    assert res.exit_code == 2 and "simulate.formulation" in res.output


def test_nonsmooth_terms_get_a_one_sided_warning(tmp_path):
    text = OSCILLATOR.replace("forces: [-c*x_dot - k*x]", "forces: [-c*sign(x_dot) - k*x]")
    result = cdyn.run(write_spec(tmp_path, text), output=False, sensitivities="k")
    warnings = [w["message"] for w in result.summary.get("warnings", [])] or \
        [result.solver.get("sensitivity_warning", "")]
    assert any("one-sided" in w and "sign" in w for w in warnings)


def test_the_compiled_backend_integrates_them_or_falls_back_with_the_reason(tmp_path):
    # where a compiler is found the C drivers integrate them (csrc/uk_sens.c) ...
    path = write_spec(tmp_path, OSCILLATOR)
    auto = cdyn.run(path, output=False, sensitivities="k")
    if compiler() is not None:
        assert auto.solver["backend"] == "compiled"
    # ... but not with dependent constraints (their KKT matrix is singular: the Python
    # backend's least squares serve), which hand the run to Python with the reason
    text = PENDULUM.replace('["x**2 + y**2 - L**2"]',
                            '["x**2 + y**2 - L**2", "2*x**2 + 2*y**2 - 2*L**2"]')
    double = cdyn.run(write_spec(tmp_path, text, "double.yaml"), output=False,
                      sensitivities="L")
    assert double.solver["backend"] == "python"
    if compiler() is not None:
        assert "sensitivities with dependent constraints run on the Python" in \
            double.solver["backend_note"]


def test_a_redundant_constraint_gives_the_same_sensitivities(tmp_path):
    # A repeated length constraint makes A rank-deficient (the KKT matrix singular): the
    # least-squares solve must give the sensitivities of the pendulum with one row.
    single = cdyn.run(write_spec(tmp_path, PENDULUM), output=False, sensitivities="L,c")
    text = PENDULUM.replace('["x**2 + y**2 - L**2"]',
                            '["x**2 + y**2 - L**2", "2*x**2 + 2*y**2 - 2*L**2"]')
    double = cdyn.run(write_spec(tmp_path, text, "double.yaml"), output=False,
                      sensitivities="L,c")
    assert double.solver["rank_A_initial"] == 1
    for name in ("L", "c"):
        assert _rel(double.sensitivity(name), single.sensitivity(name)) < 1e-8


#: A disk rolling upright without slipping (two nonholonomic rows); its inertias are
#: parameters written as expressions of R, so d/dR must move them as --set R does.
ROLLING_DISK = """
cdyn: 1
name: rolling_disk_sens
coordinates: [x, y, theta, phi]
parameters: {m: 1, R: 0.5, I_turn: m*R**2/4, I_roll: m*R**2/2, w: 1, W: 2}
mass: [m, m, I_turn, I_roll]
forces: [0, 0, -0.1*theta_dot, -0.05*phi_dot]
constraints:
  nonholonomic: [x_dot - R*cos(theta)*phi_dot, y_dot - R*sin(theta)*phi_dot]
initial: {q: {x: 0, y: 0, theta: 0, phi: 0}, q_dot: {theta: w, phi: W}}
simulate: {t_end: 3, rtol: 1e-12, atol: 1e-13}
output: {samples: 31}
"""


@pytest.mark.parametrize("formulation", ["projection", "baumgarte"])
def test_nonholonomic_sensitivities_follow_parameter_expressions(tmp_path, formulation):
    path = write_spec(tmp_path, ROLLING_DISK)
    result = cdyn.run(path, output=False, sensitivities="R,q_dot0.phi",
                      formulation=formulation)
    h = 1e-5
    up, down = (cdyn.run(path, output=False, overrides={"R": 0.5 + d},
                         formulation=formulation) for d in (h, -h))
    fd = np.hstack([up.q - down.q, up.q_dot - down.q_dot]) / (2 * h)
    S = result.sensitivity("R")
    assert _rel(S, fd) < 1e-6
    # linearised psi = x_dot - R cos(theta) phi_dot (and the y row) along R
    th, ph = result.q[:, 2], result.q_dot[:, 3]
    S_th, S_xd, S_phd = S[:, 2], S[:, 4], S[:, 7]
    row = S_xd + 0.5 * np.sin(th) * ph * S_th - 0.5 * np.cos(th) * S_phd - np.cos(th) * ph
    assert np.max(np.abs(row)) < 1e-8
    # x_dot0 = R cos(theta0) phi_dot0 is solved from the constraint: d x_dot0/d phi_dot0 = R
    assert result.sensitivity("q_dot0.phi")[0, 4] == pytest.approx(0.5, rel=1e-12)


def test_given_initial_values_written_with_a_parameter_move_with_it(tmp_path):
    text = PENDULUM.replace("parameters: {g: 9.81, L: 1.2, c: 0.2}",
                            "parameters: {g: 9.81, L: 1.2, c: 0.2, a: 0.7}").replace(
        "q: {x: 0.8}, q_dot: {x: 0.3}", "q: {x: a*L}, q_dot: {x: 0.3*a}").replace(
        "t_end: 3", "t_end: 1")
    path = write_spec(tmp_path, text)
    result = cdyn.run(path, output=False, sensitivities="a")
    h = 1e-5
    up, down = (cdyn.run(path, output=False, overrides={"a": 0.7 + d}) for d in (h, -h))
    fd = np.hstack([up.q - down.q, up.q_dot - down.q_dot]) / (2 * h)
    assert _rel(result.sensitivity("a"), fd) < 1e-6
    assert result.sensitivity("a")[0, 0] == pytest.approx(1.2, rel=1e-12)  # d(a L)/da


def test_spec_keys_and_checkpoints_are_checked(tmp_path):
    bad = OSCILLATOR.replace("atol: 1e-13}", "atol: 1e-13, sensitivities: [], "
                             "sensitivity_error_control: maybe}")
    res = cli("check", write_spec(tmp_path, bad))
    assert res.exit_code == 2
    assert "simulate.sensitivities: must be a non-empty list" in res.output
    assert "simulate.sensitivity_error_control: must be true or false" in res.output
    unknown = OSCILLATOR.replace("atol: 1e-13}", "atol: 1e-13, sensitivities: [zeta]}")
    res = cli("run", write_spec(tmp_path, unknown, "u.yaml"), "-o", tmp_path / "o.h5")
    assert res.exit_code == 2 and "simulate.sensitivities" in res.output
    assert ":9:" in res.output  # the line of simulate in the spec
    res = cli("run", write_spec(tmp_path, OSCILLATOR, "c.yaml"), "--sensitivities", "c",
              "--checkpoint-every", "1", "-o", tmp_path / "o.h5")
    assert res.exit_code == 2 and "cannot be used with sensitivities" in res.output
