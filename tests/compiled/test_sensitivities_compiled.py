"""Forward sensitivities integrated by the C drivers (csrc/uk_sens.c).

The references are independent of the engine: the closed-form solution of a damped
linear oscillator differentiated with sympy here, central differences of two plain
compiled runs of a Cartesian pendulum at p +- h, and the linearised length constraint
phi_q S_q + phi_p = 0 written out by hand. The Python backend's sensitivities are a
second, separately coded integration of the same equations: both must agree to the
tolerance of the runs.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import cdyn
from cdyn.engine.compiled.toolchain import compiler
from tests.helpers import write_spec

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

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

#: A damped Cartesian pendulum of length L with a mass m (a diagonal mass matrix):
#: y0 is solved from x0 and the constraint, so S(0) of L is nonzero (dy0/dL = L / y0).
PENDULUM = """
cdyn: 1
name: pendulum_sens_c
coordinates: [x, y]
parameters: {g: 9.81, L: 1.2, c: 0.2, m: 1.5}
mass: [[m, 0], [0, m]]
potential: m*g*y
forces: [-c*x_dot, -c*y_dot]
constraints: {holonomic: ["x**2 + y**2 - L**2"]}
initial: {q: {x: 0.8}, q_dot: {x: 0.3}, guess: {y: -1}}
simulate: {t_end: 3, rtol: 1e-11, atol: 1e-12}
output: {samples: 31}
"""


def _rel(got, ref):
    return float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))


def _closed_form():
    """x(t; m, c, k, x0, v0) of the underdamped oscillator, and its symbols."""
    t, m, c, k, x0, v0 = sp.symbols("t m c k x0 v0", positive=True)
    w = sp.sqrt(k / m - c**2 / (4 * m**2))
    a = c / (2 * m)
    x = sp.exp(-a * t) * (x0 * sp.cos(w * t) + (v0 + a * x0) / w * sp.sin(w * t))
    return x, t, {"m": m, "c": c, "k": k, "x0": x0, "v0": v0}


@pytest.mark.parametrize("method", ["DOP853", "RK45", "Radau"])
def test_oscillator_dx_dc_dx_dk_match_the_closed_form_on_the_compiled_backend(
        tmp_path, method):
    x, t, s = _closed_form()
    values = {s["m"]: M_, s["c"]: C_, s["k"]: K_, s["x0"]: X0, s["v0"]: V0}
    result = cdyn.run(write_spec(tmp_path, OSCILLATOR), output=False, backend="compiled",
                      method=method, sensitivities="c,k")
    assert result.solver["backend"] == "compiled"
    for name in ("c", "k"):
        dx = sp.diff(x, s[name])
        ref_q = sp.lambdify(t, dx.subs(values))(result.t)
        ref_v = sp.lambdify(t, sp.diff(dx, t).subs(values))(result.t)
        S = result.sensitivity(name)
        assert _rel(S[:, 0], ref_q) < 1e-8, name
        assert _rel(S[:, 1], ref_v) < 1e-8, name


@pytest.mark.parametrize("formulation", ["projection", "standard", "baumgarte"])
def test_pendulum_matches_central_differences_and_the_linearised_constraint(
        tmp_path, formulation):
    path = write_spec(tmp_path, PENDULUM)
    result = cdyn.run(path, output=False, sensitivities="L,c", formulation=formulation,
                      backend="compiled")
    assert result.solver["backend"] == "compiled"
    q = result.q
    for name, value, h in (("L", 1.2, 1e-5), ("c", 0.2, 1e-5)):
        up, down = (cdyn.run(path, output=False, overrides={name: value + d},
                             formulation=formulation, backend="compiled") for d in (h, -h))
        fd = np.hstack([up.q - down.q, up.q_dot - down.q_dot]) / (2 * h)
        S = result.sensitivity(name)
        assert _rel(S, fd) < 1e-6, name
        # phi = x^2 + y^2 - L^2: phi_q S_q + phi_L = 0 (phi_L = -2 L, 0 for c)
        phi_p = -2 * value if name == "L" else 0.0
        linearised = 2 * q[:, 0] * S[:, 0] + 2 * q[:, 1] * S[:, 1] + phi_p
        assert np.max(np.abs(linearised)) < 1e-8, name
    y0 = result.q[0, 1]
    assert result.sensitivity("L")[0, 1] == pytest.approx(1.2 / y0, rel=1e-12)


@pytest.mark.parametrize("method, formulation", [("DOP853", "projection"),
                                                 ("RK45", "baumgarte")])
def test_both_backends_agree_to_the_tolerance(tmp_path, method, formulation):
    path = write_spec(tmp_path, PENDULUM.replace("t_end: 3", "t_end: 1"))
    runs = [cdyn.run(path, output=False, sensitivities="L,c,q_dot0.x", method=method,
                     formulation=formulation, backend=backend)
            for backend in ("python", "compiled")]
    assert [r.solver["backend"] for r in runs] == ["python", "compiled"]
    for name in ("L", "c", "q_dot0.x"):
        assert _rel(runs[1].sensitivity(name), runs[0].sensitivity(name)) < 1e-8, name


def test_leaving_them_out_of_the_error_control_steps_as_the_plain_run(tmp_path):
    # Out of the control, S's share of the error norm is ~1e-100 of its own: the step
    # sizes follow the state's error alone. The error norm is an RMS over all ny entries,
    # so the uncontrolled run's norm is the plain one times sqrt(2n / ny): it takes at
    # most the plain run's steps, and the controlled run at least as many.
    text = OSCILLATOR.replace("atol: 1e-13}", "atol: 1e-13, sensitivities: [c, k], "
                              "sensitivity_error_control: false}")
    loose = cdyn.run(write_spec(tmp_path, text), output=False, backend="compiled")
    plain = cdyn.run(write_spec(tmp_path, OSCILLATOR, "plain.yaml"), output=False,
                     backend="compiled")
    controlled = cdyn.run(write_spec(tmp_path, OSCILLATOR, "c.yaml"), output=False,
                          sensitivities="c,k", backend="compiled")
    assert loose.solver["backend"] == controlled.solver["backend"] == "compiled"
    assert loose.solver["n_steps"] <= plain.solver["n_steps"] <= \
        controlled.solver["n_steps"]
    x, t, s = _closed_form()
    values = {s["m"]: M_, s["c"]: C_, s["k"]: K_, s["x0"]: X0, s["v0"]: V0}
    ref = sp.lambdify(t, sp.diff(x, s["k"]).subs(values))(loose.t)
    assert _rel(loose.sensitivity("k")[:, 0], ref) < 1e-5


def test_a_plain_run_keeps_its_library_and_numbers(tmp_path):
    # The sensitivity library is a library of its own: a run without sensitivities
    # loads the plain one, and its numbers do not depend on a sensitivity run before it.
    path = write_spec(tmp_path, PENDULUM)
    first = cdyn.run(path, output=False, backend="compiled")
    sens = cdyn.run(path, output=False, backend="compiled", sensitivities="L")
    again = cdyn.run(path, output=False, backend="compiled")
    assert first.solver["backend_note"].split()[-1] != sens.solver["backend_note"].split()[-1]
    assert np.array_equal(first.q, again.q) and np.array_equal(first.q_dot, again.q_dot)


@pytest.mark.slow  # ~30 s under load: generating the dense M's derivatives
def test_a_dense_mass_matrix_matches_central_differences(tmp_path):
    # The double pendulum in angles: M(q) dense (from its kinetic energy), no
    # constraints; its sensitivities by a mass, a length and an initial angle against
    # central differences of plain compiled runs.
    spec = "specs/lagrangian/double_pendulum_angles.yaml"
    result = cdyn.run(spec, output=False, backend="compiled", t_end=1.0,
                      sensitivities="m2,l1")
    assert result.solver["backend"] == "compiled"
    for name, h in (("m2", 1e-5), ("l1", 1e-5)):
        value = float(result.parameters[name])
        up, down = (cdyn.run(spec, output=False, backend="compiled", t_end=1.0,
                             overrides={name: value + d}) for d in (h, -h))
        fd = np.hstack([up.q - down.q, up.q_dot - down.q_dot]) / (2 * h)
        assert _rel(result.sensitivity(name), fd) < 1e-6, name
