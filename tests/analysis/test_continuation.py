"""Continuation of equilibrium branches (``cdyn continue``) against closed forms derived
by hand here, and the numeric verdicts against the symbolic ones of ``cdyn equilibria``.

- The bead on a hoop spinning at Omega (specs/stability/spinning_hoop.yaml, Omega2 =
  Omega**2): T = m R^2 (th_dot^2 + Omega2 sin^2 th)/2, V = -m g R cos th, so the amended
  potential W = -m g R cos th - m R^2 Omega2 sin^2 th / 2 has W' = m R sin th (g - R Omega2
  cos th): the bottom th = 0 for every Omega2 and, past Omega2 = g/R, the side branches
  cos th = g/(R Omega2) (a pitchfork: a branch point at Omega2 = g/R). W''(0) = m R (g - R
  Omega2): the bottom is stable below (Lagrange-Dirichlet), unstable above, and
  th'' = -(g/R - Omega2) th there: roots +-i sqrt(g/R - Omega2).
- A bead on the wire y = x^3 - p x under gravity (specs/stability/bead_cubic_wire.yaml):
  V on the wire m g (x^3 - p x) is stationary where x^2 = p/3: a fold at p = 0, the right
  point a minimum (stable), the left a maximum (unstable).
- Ziegler's double pendulum (specs/stability/ziegler_pendulum.yaml), linearised by hand:
  M = m l^2 [[3, 1], [1, 1]], K = [[2k - P l, P l - k], [-k, k]], C = c [[2, -1], [-1, 1]];
  the characteristic polynomial det(lam^2 M + lam C + K) is formed here with sympy.
  Undamped: two imaginary pairs merge where its discriminant in lam^2 vanishes. Damped:
  the Hopf load is the smallest positive root of the Routh-Hurwitz determinant
  a1 a2 a3 - a0 a3^2 - a1^2 a4 of the quartic; it tends to 41/28 k/l as c -> 0.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from cdyn.engine.analysis.continuation import (
    Continuation,
    numeric_verdict,
    parse_range,
)
from cdyn.engine.analysis.continuation_model import ContinuationModel
from cdyn.engine.analysis.verdicts import ASYMPTOTIC, STABLE, UNSTABLE
from cdyn.engine.api.loading import load
from cdyn.engine.errors import UsageError
from tests.helpers import cli_code_out

ROOT = Path(__file__).resolve().parents[2]
HOOP = ROOT / "specs/stability/spinning_hoop.yaml"
WIRE = ROOT / "specs/stability/bead_cubic_wire.yaml"
ZIEGLER = ROOT / "specs/stability/ziegler_pendulum.yaml"
DAMPED_HOOP = ROOT / "specs/lagrangian/bead_on_spinning_hoop.yaml"
G, R = 9.81, 1.0
#: Special points are located to this in the parameter (the issue's requirement).
LOCATED = 1e-8


def _run(path, name, start, stop, overrides=None):
    return Continuation(load(path, overrides), name, start, stop).run()


@pytest.fixture(scope="module")
def hoop():
    return _run(HOOP, "Omega2", 0.0, 20.0)


@pytest.fixture(scope="module")
def wire():
    return _run(WIRE, "p", -1.0, 1.0)


def _points(doc):
    return [pt for b in doc["branches"] for pt in b["points"]]


def _roots(pt):
    return np.array([complex(re, im) for re, im in pt["eigenvalues"]])


# --- the hoop: a pitchfork ------------------------------------------------------------------
def test_hoop_pitchfork_at_g_over_r(hoop):
    bps = [s for s in hoop["special_points"] if s["kind"] == "branch_point"]
    assert len(bps) == 1
    assert abs(bps[0]["p"] - G / R) < LOCATED
    assert abs(bps[0]["q"]["theta"]) < 1e-8
    assert not [s for s in hoop["special_points"] if s["kind"] != "branch_point"]


def test_hoop_side_branches_follow_cos_theta(hoop):
    side = [pt for pt in _points(hoop) if 1e-3 < abs(pt["q"]["theta"]) < 3.0]
    assert len(side) > 100
    thetas = {math.copysign(1, pt["q"]["theta"]) for pt in side}
    assert thetas == {1.0, -1.0}  # both halves of the pitchfork are followed
    for pt in side:
        assert math.cos(pt["q"]["theta"]) == pytest.approx(G / (R * pt["p"]), rel=1e-9)
        assert pt["verdict"] == STABLE  # W'' = m R^2 Omega2 sin^2 th > 0
    reach = max(abs(pt["q"]["theta"]) for pt in side)
    assert reach == pytest.approx(math.acos(G / (R * 20.0)), rel=1e-9)


def test_hoop_bottom_stable_below_unstable_above_with_its_frequency(hoop):
    bottom = [pt for pt in _points(hoop) if abs(pt["q"]["theta"]) < 1e-12]
    below = [pt for pt in bottom if pt["p"] < G / R - 1e-6]
    above = [pt for pt in bottom if pt["p"] > G / R + 1e-6]
    assert len(below) > 50 and len(above) > 50
    assert all(pt["verdict"] == STABLE for pt in below)
    assert all(pt["verdict"] == UNSTABLE for pt in above)
    for pt in below:
        omega = math.sqrt(G / R - pt["p"])
        assert np.max(_roots(pt).imag) == pytest.approx(omega, rel=1e-10)
        assert np.max(np.abs(_roots(pt).real)) < 1e-12
    for pt in above:
        assert np.max(_roots(pt).real) == pytest.approx(math.sqrt(pt["p"] - G / R), rel=1e-9)
    changes = [c for b in hoop["branches"] for c in b["verdict_changes"]]
    assert changes and all(abs(c["p"] - G / R) < LOCATED for c in changes)


# --- the cubic wire: a fold ------------------------------------------------------------------
def test_wire_fold_at_zero_and_branches_x_squared_p_over_3(wire):
    folds = [s for s in wire["special_points"] if s["kind"] == "fold"]
    assert len(folds) == 1 and abs(folds[0]["p"]) < LOCATED
    assert abs(folds[0]["q"]["x"]) < 1e-6
    assert len(wire["branches"]) == 1  # one curve through the fold, found from STOP
    pts = _points(wire)
    assert min(pt["p"] for pt in pts) > -LOCATED  # no equilibria for p < 0
    for pt in pts:
        x, p = pt["q"]["x"], pt["p"]
        assert x * x == pytest.approx(p / 3, abs=1e-12)
        assert pt["q"]["y"] == pytest.approx(x**3 - p * x, abs=1e-12)
        if x > 1e-4:
            assert pt["verdict"] == STABLE  # a minimum of m g (x^3 - p x)
        elif x < -1e-4:
            assert pt["verdict"] == UNSTABLE
    ends = sorted(pt["q"]["x"] for pt in pts if pt["p"] == 1.0)
    assert ends == pytest.approx([-math.sqrt(1 / 3), math.sqrt(1 / 3)], rel=1e-12)


# --- Ziegler's pendulum: flutter and the Hopf load -----------------------------------------
def _ziegler_polynomial(c):
    """det(lam^2 M + lam C + K) with m = l = k = 1, as a polynomial in lam with
    coefficients in P (written by hand from the spec's comments)."""
    lam, P = sp.symbols("lam P")
    M = sp.Matrix([[3, 1], [1, 1]])
    K = sp.Matrix([[2 - P, P - 1], [-1, 1]])
    C = c * sp.Matrix([[2, -1], [-1, 1]])
    return sp.Poly(sp.expand((lam**2 * M + lam * C + K).det()), lam), P


def _hopf_load(c):
    poly, P = _ziegler_polynomial(sp.Rational(c))
    a0, a1, a2, a3, a4 = poly.all_coeffs()
    hurwitz = sp.expand(a1 * a2 * a3 - a0 * a3**2 - a1**2 * a4)
    roots = [float(r) for r in sp.Poly(hurwitz, P).real_roots() if r > 0]
    return min(roots)


def test_ziegler_undamped_flutter():
    doc = _run(ZIEGLER, "P", 0.0, 3.0, {"c": "0"})
    poly, P = _ziegler_polynomial(0)
    mu = sp.Symbol("mu")
    even = poly.as_expr().subs(sp.Symbol("lam"), sp.sqrt(mu))
    disc = sp.discriminant(sp.expand(even), mu)
    expected = min(float(r) for r in sp.Poly(disc, P).real_roots() if r > 0)
    assert expected == pytest.approx(7 / 2 - math.sqrt(2), rel=1e-15)
    flutter = [s for s in doc["special_points"] if s["kind"] == "flutter"]
    assert len(flutter) == 1 and abs(flutter[0]["p"] - expected) < LOCATED
    # the double root lam^2 = mu* = -(coefficient of mu)/(2 * leading) at the merge
    coeffs = sp.Poly(sp.expand(even), mu).all_coeffs()
    mu_star = float((-coeffs[1] / (2 * coeffs[0])).subs(P, expected))
    assert flutter[0]["frequency"] == pytest.approx(math.sqrt(-mu_star), rel=1e-6)
    assert not [s for s in doc["special_points"] if s["kind"] == "hopf"]
    before = [pt for pt in _points(doc) if pt["p"] < expected - 1e-6]
    assert before and all(np.max(np.abs(_roots(pt).real)) < 1e-9 for pt in before)


@pytest.mark.slow
@pytest.mark.parametrize("c", ["0.1", "0.005"])
def test_ziegler_damped_hopf_from_routh_hurwitz(c):
    doc = _run(ZIEGLER, "P", 0.0, 3.0, {"c": c})
    expected = _hopf_load(c)
    hopf = [s for s in doc["special_points"] if s["kind"] == "hopf"]
    assert hopf and abs(hopf[0]["p"] - expected) < LOCATED
    assert not [s for s in doc["special_points"] if s["kind"] == "flutter"]
    # the pair on the axis there: lam = i omega solves the polynomial
    poly, P = _ziegler_polynomial(sp.Rational(c))
    value = complex(poly.as_expr().subs({P: expected, sp.Symbol("lam"):
                                         sp.I * hopf[0]["frequency"]}).evalf())
    assert abs(value) < 1e-7
    before = [pt for pt in _points(doc) if pt["p"] < expected - 1e-6]
    assert all(pt["verdict"] == ASYMPTOTIC for pt in before)
    if float(c) < 0.01:  # Ziegler's paradox: far below the undamped flutter load
        assert abs(hopf[0]["p"] - 41 / 28) < 0.01


def test_hopf_load_tends_to_41_over_28():
    """The Routh-Hurwitz load of this test itself tends to 41/28 (the expectation the
    damped test compares against is Ziegler's)."""
    assert abs(_hopf_load("0.0001") - 41 / 28) < 1e-6


# --- the numeric verdicts agree with the symbolic ones ---------------------------------------
@pytest.mark.parametrize("path, name, values", [
    (HOOP, "Omega2", [2, 15]),
    pytest.param(DAMPED_HOOP, "w", [2, 4], marks=pytest.mark.slow),
    (WIRE, "p", [0.5, 2]),
])
def test_numeric_verdicts_agree_with_cdyn_equilibria(path, name, values):
    import cdyn

    for value in values:
        found = cdyn.equilibria(path, {name: str(value)})
        model = ContinuationModel(load(path, {name: str(value)}), name)
        checked = 0
        for s in found.sets:
            if s.kind != "isolated":
                continue
            verdict, _ = numeric_verdict(model, s.point, float(value))
            assert verdict == s.verdict, (value, s.point)
            checked += 1
        assert checked >= 2


# --- the command -----------------------------------------------------------------------------
def test_cli_json_document(tmp_path):
    out = tmp_path / "wire.json"
    code, text = cli_code_out("continue", WIRE, "--param", "p=0.5:1", "--json", "-o", out)
    assert code == 0
    doc = json.loads(text)
    assert doc == json.loads(out.read_text())
    assert doc["parameter"] == "p"
    assert {"parameter", "branches", "special_points"} <= set(doc)
    pt = doc["branches"][0]["points"][0]
    assert set(pt) == {"p", "q", "eigenvalues", "verdict"}
    assert set(pt["q"]) == {"x", "y"} and len(pt["eigenvalues"]) == 4
    png = tmp_path / "wire.png"
    code, text = cli_code_out("plot", out, "-o", png, "--option", "coordinate=x")
    assert code == 0 and png.stat().st_size > 0
    code, text = cli_code_out("plot", out, "-o", png, "--option", "view=campbell")
    assert code == 0


@pytest.mark.parametrize("text", ["p=1", "p=1:1", "p", "=0:1", "p=a:b"])
def test_bad_range_is_refused(text):
    with pytest.raises(UsageError, match="NAME=START:STOP"):
        parse_range(text)


def test_unknown_parameter_exit_2():
    code, text = cli_code_out("continue", WIRE, "--param", "q=0:1")
    assert code == 2 and "not a parameter" in text


DISK = ROOT / "specs/tutorial/rolling_disk.yaml"


def test_parameter_defined_from_the_continued_one_is_refused():
    """I_turn = m R^2/4 would stay at its value for R = 1/2 along a branch in R."""
    with pytest.raises(UsageError, match="I_turn, I_roll are defined from 'R'"):
        ContinuationModel(load(DISK), "R")
    ContinuationModel(load(DISK, {"I_turn": "0.1", "I_roll": "0.2"}), "R")  # fixed: fine


def test_continuum_followed_as_a_set_through_one_point():
    """The rolling disk (no forces, two nonholonomic constraints) is at rest anywhere: a
    4-dimensional continuum, whose equations are dependent; it is followed through one
    point, and the note says so."""
    doc = _run(DISK, "W", 0.5, 3.0)
    assert len(doc["branches"]) == 1
    pts = doc["branches"][0]["points"]
    assert pts[0]["p"] == 0.5 and pts[-1]["p"] == 3.0
    assert all(pt["q"] == pts[0]["q"] for pt in pts)  # the representative point is held
    assert any("4-dimensional continuum" in n for n in doc["notes"])


# --- two parameters ---------------------------------------------------------------------------
def test_wire_fold_curve_in_p_and_g_stays_at_p_zero():
    """The fold of the cubic wire is at p = 0 whatever g (x^2 = p/3 holds for every g):
    the fold curve in (p, g) is the line p = 0, x = 0."""
    from cdyn.engine.analysis.two_parameter import two_parameter_document

    doc = two_parameter_document(load(WIRE), "p", -1.0, 1.0, "g", 5.0, 15.0)
    (curve,) = doc["curves"]
    assert curve["kind"] == "fold"
    g = [x["p2"] for x in curve["points"]]
    assert min(g) == pytest.approx(5.0) and max(g) == pytest.approx(15.0)
    assert all(abs(x["p"]) < LOCATED and abs(x["q"]["x"]) < 1e-6 for x in curve["points"])


@pytest.mark.slow
def test_ziegler_hopf_curve_in_p_and_c_is_the_routh_hurwitz_boundary():
    """Every point (P, c) of the Hopf curve continued from c = 0.1 down to c = 0.01 is a
    root of the Routh-Hurwitz determinant (formed here, c symbolic): P = P_H(c)."""
    from cdyn.engine.analysis.two_parameter import two_parameter_document

    doc = two_parameter_document(load(ZIEGLER), "P", 0.0, 3.0, "c", 0.1, 0.01)
    (curve,) = [c for c in doc["curves"] if c["kind"] == "hopf"]
    lam, P, c = sp.symbols("lam P c")
    M = sp.Matrix([[3, 1], [1, 1]])
    K = sp.Matrix([[2 - P, P - 1], [-1, 1]])
    C = c * sp.Matrix([[2, -1], [-1, 1]])
    a0, a1, a2, a3, a4 = sp.Poly(sp.expand((lam**2 * M + lam * C + K).det()), lam).all_coeffs()
    hurwitz = sp.Poly(sp.expand(a1 * a2 * a3 - a0 * a3**2 - a1**2 * a4), P)
    assert min(x["p2"] for x in curve["points"]) == pytest.approx(0.01)
    for x in curve["points"][::10]:
        coeffs = [float(k.subs(c, x["p2"])) for k in hurwitz.all_coeffs()]
        roots = np.roots(coeffs)
        expected = min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
        assert abs(x["p"] - expected) < LOCATED


@pytest.mark.slow
def test_stability_map_cells_that_differ_are_crossed_by_the_hopf_curve():
    """A two-parameter equilibria sweep of Ziegler's pendulum over (P, c), one `cdyn
    equilibria` verdict per cell, and the --param2 Hopf curve: wherever two neighbouring
    cells disagree, the curve passes between them."""
    import cdyn

    Ps = [1.3, 1.4, 1.45, 1.48, 1.55, 1.7]
    cs = [0.02, 0.1, 0.2]
    verdict = {}
    for P in Ps:
        for c in cs:
            (s,) = cdyn.equilibria(ZIEGLER, {"P": repr(P), "c": repr(c)}).sets
            verdict[P, c] = s.verdict
    doc = cdyn.continuation(ZIEGLER, "P=0:3", param2="c=0.2:0.02").document
    (curve,) = [k for k in doc["curves"] if k["kind"] == "hopf"]
    pts = sorted((x["p2"], x["p"]) for x in curve["points"])
    P_on_curve = lambda c: float(np.interp(c, [a for a, _ in pts], [b for _, b in pts]))  # noqa: E731
    differing = 0
    for c in cs:
        for P0, P1 in zip(Ps, Ps[1:], strict=False):
            if verdict[P0, c] != verdict[P1, c]:
                differing += 1
                assert P0 < P_on_curve(c) < P1
            else:
                assert not P0 < P_on_curve(c) < P1
    for P in Ps:
        for c0, c1 in zip(cs, cs[1:], strict=False):
            crossed = (P_on_curve(c0) - P) * (P_on_curve(c1) - P) < 0
            assert crossed == (verdict[P, c0] != verdict[P, c1])
    assert differing == len(cs)  # each row of the map changes once
