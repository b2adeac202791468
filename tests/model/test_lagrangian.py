"""Lagrangian input: `kinetic_energy` T(q, q_dot, t) and `dissipation` D.

References are independent of cdyn's derivation: Lagrange's equations from sympy's
``euler_equations`` (a different route: q(t) as functions, d/dt of dL/dq_dot), closed
forms (an isotropic oscillator seen from a rotating frame, a particle in a frame driven
as sin t), the double pendulum written in Cartesian coordinates with length constraints,
and the heavy top's nutation bounds from its three conserved quantities.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
import sympy as sp
from sympy.calculus.euler import euler_equations
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.errors import SpecError
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.initial import consistent_initial_state
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.run.simulate import RunRequest, simulate
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import ROOT

SPECS = ROOT / "specs" / "lagrangian"
runner = CliRunner()


def spec_of(text: str, overrides=None):
    return load_spec_text(textwrap.dedent(text), "s.yaml", overrides)


def lagrange_accelerations(T: sp.Expr, V: sp.Expr, D: sp.Expr, q, q_dot, t) -> sp.Matrix:
    """q_ddot from Lagrange's equations d/dt dL/dq_dot - dL/dq = -dD/dq_dot, derived by
    sympy's euler_equations with q as functions of t (not cdyn's derivation)."""
    f = [sp.Function(f"f{i}")(t) for i in range(len(q))]
    to_f = {**{v: sp.diff(fi, t) for v, fi in zip(q_dot, f, strict=True)},
            **dict(zip(q, f, strict=True))}
    L = (T - V).xreplace(to_f)
    lhs = [-eq.lhs for eq in euler_equations(L, f, t)]  # d/dt dL/dfdot - dL/df
    lhs = [e + sp.diff(D, v).xreplace(to_f) for e, v in zip(lhs, q_dot, strict=True)]
    acc = [sp.Symbol(f"a{i}") for i in range(len(q))]
    back = {}
    for fi, ai in zip(f, acc, strict=True):
        back[sp.diff(fi, t, 2)] = ai
    lhs = [e.subs(back) for e in lhs]
    back = {}
    for fi, vi in zip(f, q_dot, strict=True):
        back[sp.diff(fi, t)] = vi
    lhs = [e.subs(back).subs(dict(zip(f, q, strict=True))) for e in lhs]
    sol = sp.solve(lhs, acc, dict=True)[0]
    return sp.Matrix([sol[a] for a in acc])


def assert_same_at_random_states(a: sp.Matrix, b: sp.Matrix, symbols, subs, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(5):
        point = {s: float(rng.uniform(0.3, 1.2)) for s in symbols}
        va = np.array(a.xreplace(subs).xreplace(point).evalf(), dtype=float)
        vb = np.array(b.xreplace(subs).xreplace(point).evalf(), dtype=float)
        np.testing.assert_allclose(va, vb, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------------------
# the derivation against Lagrange's equations
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["double_pendulum_angles", "heavy_top_euler",
                                  "bead_on_spinning_hoop"])
def test_accelerations_equal_lagrange_equations(name):
    spec = load_spec(SPECS / f"{name}.yaml")
    system = ConstrainedSystem(spec)
    V = spec.potential if spec.potential is not None else sp.Integer(0)
    D = spec.dissipation if spec.dissipation is not None else sp.Integer(0)
    reference = lagrange_accelerations(spec.kinetic_energy, V, D, spec.q, spec.q_dot, spec.t)
    assert_same_at_random_states(system.acceleration, reference, (*spec.q, *spec.q_dot),
                                 spec.parameter_substitution())


def test_mass_matrix_is_the_velocity_hessian_and_free_of_velocities():
    spec = load_spec(SPECS / "heavy_top_euler.yaml")
    system = ConstrainedSystem(spec)
    th = spec.q[0]
    I1, I3 = spec.parameters["I1"], spec.parameters["I3"]
    by_hand = sp.Matrix([[I1, 0, 0],
                         [0, I1 * sp.sin(th)**2 + I3 * sp.cos(th)**2, I3 * sp.cos(th)],
                         [0, I3 * sp.cos(th), I3]])
    assert (system.M - by_hand).applyfunc(sp.simplify) == sp.zeros(3, 3)
    assert not system.M.free_symbols & set(spec.q_dot)


def test_kinetic_energy_parts_and_amended_potential():
    spec = load_spec(SPECS / "bead_on_spinning_hoop.yaml")
    system = ConstrainedSystem(spec)
    m, R, w, g = (spec.parameters[k] for k in ("m", "R", "w", "g"))
    th, th_dot = spec.q[0], spec.q_dot[0]
    T2, T1, T0 = system.kinetic_energy_parts
    assert sp.simplify(T2 - m * R**2 * th_dot**2 / 2) == 0
    assert T1 == 0
    assert sp.simplify(T0 - m * R**2 * w**2 * sp.sin(th)**2 / 2) == 0
    assert sp.simplify(system.amended_potential
                       - (-m * g * R * sp.cos(th) - m * R**2 * w**2 * sp.sin(th)**2 / 2)) == 0
    # A mass spec has no kinetic energy parts; its amended potential is V (or None).
    mass_spec = spec_of("""
        coordinates: [x]
        potential: x**2/2
    """)
    mass_system = ConstrainedSystem(mass_spec)
    assert mass_system.kinetic_energy_parts is None
    assert mass_system.amended_potential == mass_spec.potential
    assert ConstrainedSystem(spec_of("coordinates: [x]\n")).amended_potential is None
    # T0 without a potential: the amended potential is -T0.
    no_v = ConstrainedSystem(spec_of("""
        coordinates: [x]
        kinetic_energy: x_dot**2/2 + x**2/2
    """))
    assert sp.simplify(no_v.amended_potential + no_v.q[0]**2 / 2) == 0


ROTATING_OSCILLATOR = """
    # An isotropic oscillator (inertial X'' = -k X) seen from a frame rotating at W:
    # T has all three parts (T1 gyroscopic, T0 centrifugal).
    coordinates: [x, y]
    parameters: {k: 2, W: 0.7}
    kinetic_energy: ((x_dot - W*y)**2 + (y_dot + W*x)**2)/2
    potential: k*(x**2 + y**2)/2
    initial: {q: {x: 1, y: 0.2}, q_dot: {x: -0.3, y: 0.5}}
    simulate: {t_end: 8, rtol: 1e-12, atol: 1e-14}
    output: {samples: 201}
"""


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_rotating_frame_matches_inertial_closed_form(backend):
    if backend == "compiled" and compiler() is None:
        pytest.skip("no C compiler")
    spec = spec_of(ROTATING_OSCILLATOR)
    sim = simulate(spec, RunRequest(backend=backend))
    assert sim.traj.status == "ok"
    k, W = 2.0, 0.7
    t = sim.data["t"]
    X0 = np.array([1.0, 0.2])
    V0 = np.array([-0.3 - W * 0.2, 0.5 + W * 1.0])  # inertial velocity at t = 0
    s = np.sqrt(k)
    X = np.outer(np.cos(s * t), X0) + np.outer(np.sin(s * t) / s, V0)
    c, sn = np.cos(W * t), np.sin(W * t)  # rotating-frame coordinates: R(-W t) X
    x = c * X[:, 0] + sn * X[:, 1]
    y = -sn * X[:, 0] + c * X[:, 1]
    np.testing.assert_allclose(sim.data["q"], np.column_stack([x, y]), atol=1e-9)
    # The Jacobi integral h = T2 - T0 + V is recorded and conserved.
    assert list(spec.invariants) == ["jacobi_integral"]
    inv = sim.data["invariants"][:, 0]
    assert np.abs(inv - inv[0]).max() < 1e-10


def test_driven_frame_time_derivative_term_matches_closed_form():
    # T = (x_dot + sin t)**2/2: d/dt (x_dot + sin t) = 0, so x'' = -cos t.
    spec = spec_of("""
        coordinates: [x]
        kinetic_energy: (x_dot + sin(t))**2/2
        initial: {q: {x: 0.4}, q_dot: {x: 0.1}}
        simulate: {t_end: 5, rtol: 1e-12, atol: 1e-14}
        output: {samples: 51}
    """)
    system = ConstrainedSystem(spec)
    assert sp.simplify(system.acceleration[0] + sp.cos(spec.t)) == 0
    sim = simulate(spec, RunRequest(backend="python"))
    t = sim.data["t"]
    np.testing.assert_allclose(sim.data["q"][:, 0], 0.4 + 0.1 * t + np.cos(t) - 1, atol=1e-10)
    assert not spec.energy_verdict.conserved
    assert "kinetic energy depends on t" in spec.energy_verdict.reason
    assert "energy" not in spec.invariants and "jacobi_integral" not in spec.invariants


def test_dissipation_adds_minus_its_velocity_gradient():
    spec = spec_of("""
        coordinates: [x, y]
        parameters: {c: 0.3}
        mass: [2, 3]
        forces: [1, 0]
        dissipation: c*(x_dot**2 + x_dot*y_dot + y_dot**2)/2
    """)
    system = ConstrainedSystem(spec)
    c = spec.parameters["c"]
    xd, yd = spec.q_dot
    expected = sp.Matrix([1 - c * (2 * xd + yd) / 2, -c * (xd + 2 * yd) / 2])
    assert (system.Q - expected).applyfunc(sp.expand) == sp.zeros(2, 1)
    # The mass spec keeps its recorded energy invariant only with a potential (none here).
    assert "energy" not in spec.invariants


# --------------------------------------------------------------------------------------
# the spec: refusals and the conserved quantity
# --------------------------------------------------------------------------------------


def problems(text: str) -> str:
    with pytest.raises(SpecError) as info:
        spec_of(text)
    return str(info.value)


def test_mass_and_kinetic_energy_together_refused_saying_which_to_keep():
    text = problems("""
        coordinates: [x]
        mass: [1]
        kinetic_energy: x_dot**2/2
    """)
    assert "s.yaml:4: kinetic_energy:" in text
    assert "keep one" in text and "Keep `kinetic_energy`" in text and "keep `mass`" in text


@pytest.mark.parametrize("T", ["x_dot**3/3 + x_dot**2/2", "sqrt(1 + x_dot**2)",
                               "cos(x_dot) + x_dot**2"])
def test_kinetic_energy_above_quadratic_refused(T):
    text = problems(f"""
        coordinates: [x]
        kinetic_energy: {T}
    """)
    assert "s.yaml:3: kinetic_energy: must be a polynomial of degree at most 2" in text


def test_kinetic_energy_without_a_velocity_squared_refused():
    text = problems("""
        coordinates: [x, y]
        kinetic_energy: x_dot**2/2 + y_dot*x
    """)
    assert "kinetic_energy: has no quadratic term in y_dot" in text


def test_not_positive_definite_at_initial_state_gets_the_singular_mass_error():
    # The top's M is singular at th = 0 (Euler angles degenerate).
    spec = load_spec(SPECS / "heavy_top_euler.yaml", {})
    text = spec.text.replace("q: {th: 0.8", "q: {th: 0")
    spec = load_spec_text(text, "top.yaml")
    with pytest.raises(SpecError) as info:
        consistent_initial_state(LambdifiedModel(ConstrainedSystem(spec)))
    message = str(info.value)
    assert "kinetic_energy:" in message and "not positive definite at the initial state" in message
    assert f"top.yaml:{spec.lines['kinetic_energy']}:" in message
    # An indefinite T (negative kinetic energy in y).
    indefinite = spec_of("""
        coordinates: [x, y]
        kinetic_energy: (x_dot**2 - y_dot**2)/2
    """)
    with pytest.raises(SpecError, match="kinetic_energy: kinetic energy .* not positive "
                                        "definite .*smallest eigenvalue -1.000e\\+00"):
        consistent_initial_state(LambdifiedModel(ConstrainedSystem(indefinite)))


def test_cli_check_reports_the_form_and_refuses_bad_kinetic_energy(tmp_path):
    result = runner.invoke(app, ["check", str(SPECS / "bead_on_spinning_hoop.yaml")])
    assert result.exit_code == 0, result.output
    assert "mass          from kinetic_energy T = T2 + T0" in result.stdout
    assert "energy        not conserved (`dissipation` is given); no energy invariant" in (
        result.stdout)
    undamped = runner.invoke(app, ["check", str(SPECS / "bead_on_spinning_hoop.yaml"),
                                   "--set", "c=0"])
    assert "energy        conserved: jacobi_integral = h = T2 - T0 + V" in undamped.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("coordinates: [x]\nkinetic_energy: x_dot**4\n", encoding="utf-8")
    result = runner.invoke(app, ["check", str(bad)])
    assert result.exit_code == 2
    assert "bad.yaml:2: kinetic_energy: must be a polynomial" in result.stderr
    assert "Traceback" not in result.output


def test_cli_equations_prints_derived_mass_and_forces():
    result = runner.invoke(app, ["equations", str(SPECS / "bead_on_spinning_hoop.yaml")])
    assert result.exit_code == 0, result.output
    line = next(x for x in result.stdout.splitlines() if x.startswith("M[0] = "))
    M_text, Q_text = line[len("M[0] = "):].split("    Q[0] = ")
    m, R, g, w, c, th, th_dot = sp.symbols("m R g w c th th_dot", real=True)
    names = {str(s): s for s in (m, R, g, w, c, th, th_dot)}
    M = sp.sympify(M_text.strip("[]"), locals=names)  # cdyn's own output: trusted text
    Q = sp.sympify(Q_text, locals=names)
    assert sp.simplify(M - m * R**2) == 0
    by_hand = m * R**2 * w**2 * sp.sin(th) * sp.cos(th) - m * g * R * sp.sin(th) \
        - c * R**2 * th_dot
    assert sp.simplify(Q - by_hand) == 0


@pytest.mark.parametrize(("extra", "conserved", "reason"), [
    ("", "energy", None),
    ("forces: [0, -0.1*y_dot]", None, "`forces` are given"),
    ("forces: [0, -c*y_dot]", "energy", None),  # c = 0 at the parameter values
    ("dissipation: x_dot**2", None, "`dissipation` is given"),
    ("constraints: {holonomic: [x - y - sin(t)]}", None, "depends on t (rheonomic)"),
    ("constraints: {holonomic: [x - y**2]}", "energy", None),
    ("constraints: {nonholonomic: [x_dot - y*y_dot]}", "energy", None),
    ("constraints: {nonholonomic: [x_dot - 1]}", None, "not homogeneous of degree 1"),
    ("constraints: {nonholonomic: [x_dot - t*y_dot]}", None, "nonholonomic constraint "
                                                             "depends on t"),
])
def test_energy_named_conserved_only_where_it_is(extra, conserved, reason):
    spec = spec_of(f"""
        coordinates: [x, y]
        parameters: {{c: 0}}
        kinetic_energy: (2*x_dot**2 + y_dot**2)/2 + x_dot*y_dot*x**2/4
        potential: x**2 + y**4
        {extra}
    """)
    verdict = spec.energy_verdict
    assert verdict.name == conserved
    if conserved:
        x, y = spec.q
        xd, yd = spec.q_dot
        T = (2 * xd**2 + yd**2) / 2 + xd * yd * x**2 / 4
        assert sp.simplify(spec.invariants["energy"] - (T + x**2 + y**4)) == 0
    else:
        assert reason in verdict.reason
        assert "energy" not in spec.invariants and "jacobi_integral" not in spec.invariants


def test_mass_spec_with_working_forces_has_no_energy_invariant():
    # `mass` + `potential` records `energy` as an invariant only where it is conserved, as
    # `kinetic_energy` does (it used to be added whatever the verdict, so `cdyn check`
    # said "no energy invariant" and then listed it).
    spec = spec_of("""
        coordinates: [x]
        forces: [-x_dot]
        potential: x**2/2
    """)
    assert "energy" not in spec.invariants
    assert not spec.energy_verdict.conserved


def test_energy_name_taken_by_the_user_is_not_overwritten():
    spec = spec_of("""
        coordinates: [x]
        kinetic_energy: x_dot**2/2
        potential: x**2/2
        invariants: {energy: x}
    """)
    assert spec.invariants["energy"] == spec.q[0]
    assert any("'energy' is declared" in w for w in spec.warnings)


def test_undamped_hoop_conserves_jacobi_integral_not_t_plus_v():
    spec = load_spec(SPECS / "bead_on_spinning_hoop.yaml", {"c": "0"})
    assert list(spec.invariants) == ["jacobi_integral"]
    sim = simulate(spec, RunRequest(backend="python", rtol=1e-12, atol=1e-14))
    h = sim.data["invariants"][:, 0]
    assert np.abs(h - h[0]).max() < 1e-9
    th, th_dot = sim.data["q"][:, 0], sim.data["q_dot"][:, 0]
    m, R, g, w = 1.0, 1.0, 9.81, 4.0
    T_plus_V = m * R**2 * (th_dot**2 + w**2 * np.sin(th)**2) / 2 - m * g * R * np.cos(th)
    assert np.ptp(T_plus_V) > 1e-3  # T + V is not conserved in the rotating frame


# --------------------------------------------------------------------------------------
# the references: double pendulum both ways, the heavy top's nutation bounds
# --------------------------------------------------------------------------------------


def pendulum_pair(t_end: float, backend: str) -> tuple[np.ndarray, np.ndarray]:
    """(angles from the T, V spec, angles from the Cartesian spec via atan2), shape (N, 2)
    each, at the same samples over [0, t_end], both at rtol 1e-12."""
    out = []
    for name in ("double_pendulum_angles", "double_pendulum_cartesian"):
        spec = load_spec(SPECS / f"{name}.yaml")
        sim = simulate(spec, RunRequest(backend=backend, t_end=t_end, rtol=1e-12,
                                        atol=1e-14))
        assert sim.traj.status == "ok"
        assert sim.solver_info["backend"] == backend
        out.append((sim.data["t"], sim.data["q"]))
    (t_a, q_a), (t_c, q_c) = out
    # The same output grid from two specs (np.linspace of the same arguments).
    np.testing.assert_allclose(t_a, t_c, rtol=0, atol=1e-12 * max(1.0, float(t_a[-1])))
    x1, y1, x2, y2 = q_c.T
    angles = np.column_stack([np.arctan2(x1, -y1), np.arctan2(x2 - x1, -(y2 - y1))])
    return q_a, angles


def test_double_pendulum_angles_equal_cartesian_with_length_constraints_short():
    q_a, q_c = pendulum_pair(2.0, "python")
    np.testing.assert_allclose(q_a, q_c, rtol=0, atol=1e-8)


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
def test_double_pendulum_both_ways_compiled_over_ten_seconds():
    # The derived M and Q flow into the generated C unchanged.
    q_a, q_c = pendulum_pair(10.0, "compiled")
    np.testing.assert_allclose(q_a, q_c, rtol=0, atol=1e-8)
    assert np.abs(q_a).max() > 0.4  # a real swing, not a rest state


@pytest.mark.slow
def test_double_pendulum_both_ways_python_over_ten_seconds():
    q_a, q_c = pendulum_pair(10.0, "python")
    np.testing.assert_allclose(q_a, q_c, rtol=0, atol=1e-8)


def top_nutation_bounds(I1, I3, mgl, th0, th_dot0, ph_dot0, ps_dot0) -> tuple[float, float]:
    """(th_min, th_max) of the heavy symmetric top, from its conserved energy E and
    momenta p_ps = I3 w3, p_ph = I1 sin^2 th ph_dot + p_ps cos th (w3 = ps_dot + cos th
    ph_dot): with u = cos th, u_dot^2 = f(u) = (1 - u^2)(alpha - beta u) - (b - a u)^2,
    alpha = 2 E'/I1, E' = E - p_ps^2/(2 I3), beta = 2 mgl/I1, a = p_ps/I1, b = p_ph/I1.
    The motion lies between the two roots of the cubic f in [-1, 1]."""
    u0 = np.cos(th0)
    w3 = ps_dot0 + u0 * ph_dot0
    p_ps = I3 * w3
    p_ph = I1 * np.sin(th0)**2 * ph_dot0 + p_ps * u0
    E = I1 * (th_dot0**2 + np.sin(th0)**2 * ph_dot0**2) / 2 + I3 * w3**2 / 2 + mgl * u0
    E_prime = E - p_ps**2 / (2 * I3)
    alpha, beta, a, b = 2 * E_prime / I1, 2 * mgl / I1, p_ps / I1, p_ph / I1
    one_minus_u2 = np.polynomial.Polynomial([1, 0, -1])
    f = one_minus_u2 * np.polynomial.Polynomial([alpha, -beta]) \
        - np.polynomial.Polynomial([b, -a])**2
    roots = f.roots()
    real = np.sort(roots[np.abs(roots.imag) < 1e-12].real)
    inside = real[(real >= -1) & (real <= 1)]
    assert len(inside) == 2, roots
    u_low, u_high = inside
    return float(np.arccos(u_high)), float(np.arccos(u_low))


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_heavy_top_stays_within_and_touches_its_nutation_bounds(backend):
    if backend == "compiled" and compiler() is None:
        pytest.skip("no C compiler")
    spec = load_spec(SPECS / "heavy_top_euler.yaml")
    text = spec.text.replace("samples: 4001", "samples: 20001")
    spec = load_spec_text(text, "top.yaml")
    sim = simulate(spec, RunRequest(backend=backend))
    assert sim.traj.status == "ok"
    th = sim.data["q"][:, 0]
    th_min, th_max = top_nutation_bounds(1.0, 0.4, 1 * 9.81 * 0.3, 0.8, 0.0, 1.0, 12.0)
    assert th_min > 0.5  # theta stays far from 0, where M is singular
    # Within the bounds (to the integration error) ...
    assert th.min() >= th_min - 1e-9 and th.max() <= th_max + 1e-9
    # ... and touching both: at a turning point th_dot = 0, so the samples (spacing
    # 5e-4) miss it by at most th_ddot dt^2/8 ~ 1e-7.
    assert th.min() - th_min < 1e-6 and th_max - th.max() < 1e-6
    # Several nutation periods, and the conserved quantities hold along the run.
    crossings = np.count_nonzero(np.diff(np.sign(th - (th_min + th_max) / 2)))
    assert crossings >= 10
    names = list(spec.invariants)
    assert names == ["p_ph", "p_ps", "energy"]
    inv = sim.data["invariants"]
    assert np.abs(inv - inv[0]).max() < 1e-9
