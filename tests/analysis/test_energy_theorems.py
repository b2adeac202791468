"""The energy theorems and the verdict they prove: Lagrange-Dirichlet (also at degenerate
minima), Kelvin-Tait-Chetaev, Kelvin-Chetaev instability, the Morse-Bott set form, each
on systems where its hypotheses hold and where they fail. Expected verdicts are derived
here from the restricted (amended) potential with sympy, not with the code under test."""

from __future__ import annotations

import textwrap

import pytest
import sympy as sp

from cdyn.engine.analysis.classify import analyze
from cdyn.engine.analysis.strict_minimum import NOT_MINIMUM, STRICT, UNDECIDED, strict_minimum
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import ROOT

BEAD = ROOT / "specs" / "stability" / "bead_quartic_wire.yaml"
HOOP = ROOT / "specs" / "stability" / "spinning_hoop.yaml"
EX08B = ROOT / "specs" / "paper" / "ex08b_paraboloid_ring.yaml"
EX05 = ROOT / "specs" / "paper" / "ex05_potential_nonholonomic.yaml"
U, S, A, I_ = ("conditionally unstable", "conditionally stable",
               "conditionally asymptotically stable", "inconclusive")
LIN, LD, KTC, KC, MB = ("linearisation (Main Result)", "Lagrange-Dirichlet",
                        "Kelvin-Tait-Chetaev", "Kelvin-Chetaev instability",
                        "Morse-Bott set stability")
LINEAR = "linear system"


def sets_of(path, **overrides) -> list[dict]:
    doc, _ = analyze(load_spec(path, {k: str(v) for k, v in overrides.items()}))
    return doc["sets"]


def theorem(s: dict, name: str) -> dict:
    return next(t for t in s["theorems"] if t["theorem"] == name)


def bead_expectation(a: float, x: float) -> str:
    """Restricted potential of the bead, m g (x^4 - a x^2), classified by hand: the sign
    of the first nonvanishing derivative at x."""
    X = sp.Symbol("X")
    w = 9.81 * (X**4 - a * X**2)
    for k in range(2, 5):
        d = float(sp.diff(w, X, k).subs(X, x))
        if abs(d) > 1e-12:
            return "min" if (k % 2 == 0 and d > 0) else "not min"
    return "undecided"


@pytest.mark.parametrize("c", [None, 0])
def test_bead_minima_stable_by_lagrange_dirichlet(c):
    # c = None: the spec's own c = 0; c = 0 through --set: the force -c*x_dot is compared
    # with zero after substitution, so the theorem applies in both
    sets = sets_of(BEAD, **({} if c is None else {"c": c}))
    assert len(sets) == 3
    for s in sets:
        x = s["point"]["x"]
        if bead_expectation(1.0, x) == "min":
            assert abs(abs(x) - (0.5) ** 0.5) < 1e-12
            assert (s["verdict"], s["proof"], s["main_result"]) == (S, LD, I_)
            assert theorem(s, LD)["eigenvalues"] == pytest.approx([4 * 9.81])
        else:
            assert abs(x) < 1e-12
            assert (s["verdict"], s["proof"]) == (U, LIN)


def test_bead_damped_asymptotic_by_linearisation_and_by_kelvin_tait_chetaev():
    for s in sets_of(BEAD, c=0.3):
        if bead_expectation(1.0, s["point"]["x"]) == "min":
            assert (s["verdict"], s["proof"]) == (A, LIN)
            assert KTC in s["proofs"]
            assert theorem(s, KTC)["conclusion"] == "asymptotically stable"
            assert theorem(s, LD)["hypotheses_met"] is False  # Q_nc != 0
        else:  # a maximum with complete dissipation: unstable by both
            assert (s["verdict"], s["proof"]) == (U, LIN)
            assert KC in s["proofs"]


@pytest.mark.parametrize("c,verdict,proof", [(0, S, LD), (0.3, A, KTC)])
def test_bead_flat_wire_degenerate_minimum(c, verdict, proof):
    # a = 0: the restricted potential m g x^4 has a strict minimum the Hessian misses;
    # the linearisation has extra zero roots
    assert bead_expectation(0.0, 0.0) == "min"
    (s,) = sets_of(BEAD, a=0, c=c)
    assert (s["main_result"], s["verdict"], s["proof"]) == (I_, verdict, proof)


def hoop_W_second_derivative(omega2: float, theta: float) -> float:
    th = sp.Symbol("th")
    m, g, R = 1, 9.81, 1
    W = -m * g * R * sp.cos(th) - m * R**2 * omega2 * sp.sin(th) ** 2 / 2  # V - T0
    return float(sp.diff(W, th, 2).subs(th, theta))


@pytest.mark.parametrize("omega2", [4.0, 9.81, 20.0])
def test_spinning_hoop_by_the_amended_potential(omega2):
    sets = sets_of(HOOP, Omega2=omega2)
    by_theta = {round(s["point"]["theta"], 9): s for s in sets}
    bottom = by_theta[0.0]
    curvature = hoop_W_second_derivative(omega2, 0.0)
    if omega2 < 9.81:
        assert curvature > 0 and (bottom["verdict"], bottom["proof"]) == (S, LD)
    elif omega2 == 9.81:  # W = const + m g R theta^4 / 8: decided at order 4
        assert abs(curvature) < 1e-12
        assert (bottom["verdict"], bottom["proof"]) == (S, LD)
    else:  # V alone (curvature m g R > 0) would call it stable
        assert curvature < 0 and bottom["verdict"] == U
    side = [s for s in sets if 0.1 < abs(s["point"]["theta"]) < 3.0]
    if omega2 > 9.81:
        theta_side = float(sp.acos(9.81 / omega2))
        assert hoop_W_second_derivative(omega2, theta_side) > 0
        assert side and all(abs(abs(s["point"]["theta"]) - theta_side) < 1e-9 for s in side)
        assert all((s["verdict"], s["proof"]) == (S, LD) for s in side)
    else:
        assert not side


GYRO = """
cdyn: 1
name: gyro
coordinates: [x, y]
parameters: {k: 1, w: 3, c: 0}
mass: [1, 1]
potential: "k*(x**2 + y**2)/2"
forces: ["w*y_dot - c*x_dot", "-w*x_dot - c*y_dot"]
initial: {q: {x: 0.1, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 1}
equilibria: {bounds: {x: [-1, 1], y: [-1, 1]}}
"""


def gyro_sets(**values) -> list[dict]:
    text = GYRO.replace("{k: 1, w: 3, c: 0}", "{" + ", ".join(
        f"{k}: {v}" for k, v in {"k": 1, "w": 3, "c": 0, **values}.items()) + "}")
    doc, _ = analyze(load_spec_text(textwrap.dedent(text)))
    return doc["sets"]


def test_gyroscopic_forces_keep_a_minimum_stable():
    # power q_dot^T Q_nc = w y_dot x_dot - w x_dot y_dot = 0: gyroscopic; V strict minimum
    (s,) = gyro_sets(k=1)
    ktc = theorem(s, KTC)
    assert ktc["hypotheses_met"] and ktc["conclusion"] == "stable"
    assert theorem(s, LD)["hypotheses_met"] is False
    # the system is linear, so its exact test decides first; Kelvin-Tait-Chetaev agrees
    assert (s["verdict"], s["proof"]) == (S, LINEAR) and KTC in s["proofs"]


def test_gyroscopic_stabilisation_of_a_maximum_is_decided_by_the_linear_system():
    # k = -1, w = 3: lam^4 + (w^2 + 2k) lam^2 + k^2 has purely imaginary roots (w^2 > 4),
    # four distinct ones (the discriminant of the quadratic in lam^2, 49 - 4 != 0), so
    # they are semisimple: the linear system is stable. No energy theorem applies (no
    # minimum, no dissipation): only the exact linear test decides.
    lam = sp.Symbol("lam")
    roots = sp.Poly(lam**4 + (9 - 2) * lam**2 + 1, lam).nroots()
    assert all(abs(complex(r).real) < 1e-12 for r in roots)
    assert len({complex(r) for r in roots}) == 4
    (s,) = gyro_sets(k=-1)
    assert (s["verdict"], s["proof"], s["main_result"]) == (S, LINEAR, I_)
    assert not theorem(s, KTC)["hypotheses_met"] and not theorem(s, KC)["hypotheses_met"]


def test_instability_needs_complete_dissipation():
    # maximum with full damping: linearisation and Kelvin-Chetaev both say unstable
    (s,) = gyro_sets(k=-1, w=0, c=0.5)
    assert s["verdict"] == U and KC in s["proofs"]
    # maximum undamped, gyroscopic: Kelvin-Chetaev's hypotheses fail
    (s,) = gyro_sets(k=-1, w=3, c=0)
    assert theorem(s, KC)["hypotheses_met"] is False


CIRCULATORY = """
cdyn: 1
name: circulatory
coordinates: [x, y]
parameters: {b: 0.5}
mass: [1, 1]
potential: "(x**2 + y**2)/2"
forces: ["b*y", "-b*x"]
initial: {q: {x: 0.1, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 1}
equilibria: {bounds: {x: [-1, 1], y: [-1, 1]}}
"""


def test_position_forces_break_the_energy_theorems():
    # a circulatory force b(y, -x): lam^2 + 1 = +-i b: roots with positive real part
    doc, _ = analyze(load_spec_text(CIRCULATORY))
    (s,) = doc["sets"]
    for name in (LD, KTC, KC):
        assert theorem(s, name)["hypotheses_met"] is False
    assert (s["verdict"], s["proof"]) == (U, LIN)


def test_morse_bott_ring_of_example_8b_is_stable():
    # W on the paraboloid = (k1 r^4/4 + k r^2)/2, k1 = 2, k = -4: critical at r = 2,
    # radial second derivative (3 k1 r^2 + 2 k)/2 = 8 > 0: a Morse-Bott minimum circle
    r = sp.Symbol("r")
    W = (2 * r**4 / 4 - 4 * r**2) / 2
    assert sp.diff(W, r).subs(r, 2) == 0 and sp.diff(W, r, 2).subs(r, 2) == 8
    ring = next(s for s in sets_of(EX08B) if s["kind"] == "continuum")
    assert (ring["main_result"], ring["verdict"], ring["proof"]) == (I_, S, MB)


def test_morse_bott_needs_a_constant_potential_along_the_set():
    # Example 5: the line x = z = 0 is held by the nonholonomic constraint; V = y^2 on it
    (line,) = sets_of(EX05)
    mb = theorem(line, MB)
    assert mb["hypotheses_met"] is False
    assert mb["hypotheses"][-1]["name"] == "V - T0 constant along the set"
    assert line["verdict"] == I_


X, Y = sp.symbols("X Y")


@pytest.mark.parametrize("W,expected", [
    (X**4 + Y**4, STRICT),                   # degenerate in both directions
    (X**4 - Y**4, NOT_MINIMUM),
    (X**2 + Y**3, NOT_MINIMUM),              # odd along the null direction
    (Y**2 - 2 * Y * X**2, NOT_MINIMUM),      # on Y = X^2: -X^4
    (Y**2 - 2 * Y * X**2 + 2 * X**4, STRICT),  # = (Y - X^2)^2 + X^4
    ((Y - X**2) ** 2 + Y**4, UNDECIDED),     # ~ X^8 on Y = X^2: beyond order 6
])
def test_strict_minimum_by_higher_order_terms(W, expected):
    assert strict_minimum(W, [], (X, Y), {X: 0, Y: 0}).kind == expected
