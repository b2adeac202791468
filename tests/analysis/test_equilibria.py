"""`cdyn equilibria` against independent derivations (Udwadia & Bulatovic, Sec. 4).

Nothing here comes from cdyn. Every expected equilibrium set, characteristic polynomial
(Eq. 125, det[lam^2 I - lam dF/dq_dot - dF/dq] at (q*, 0), M = I), zero-root count and
region boundary was derived by hand. Each was then re-checked with a scratch sympy script
outside the repository, which writes q'' = Q + A^T (A A^T)^-1 (b - A Q) from Eq. (5) for
each example and linearizes it at rest. Where a closed form is printed in the paper, it was
checked against that derivation and not copied. Corrections are noted at each example and
follow specs/paper/ERRATA.md.

The paper's own verdict (field `main_result`) follows the Main Result and Remark 2: a root
with Re > 0 gives "conditionally unstable". 2(n - m) roots with Re < 0 and exactly 2m zero
roots give "conditionally stable" when u > 0 and "conditionally asymptotically stable" when
u = 0. Otherwise it is "inconclusive". The set's `verdict` is the strongest result proven:
the Main Result where it decides (`proof` "linearisation (Main Result)"), else an energy
theorem. In Ex 8 (a potential, no other forces, one holonomic constraint) the Main Result is
undecided at the minima of V on the constraint; there the test re-derives with sympy, from V
written on the constraint surface, that the minimum is strict (Lagrange-Dirichlet, degenerate
ones by the lowest nonvanishing order) or that a one-parameter set is a Morse-Bott minimum
(V constant along it, second derivative across it positive) and expects "conditionally
stable" with that proof. Ex 11's stable stretches are proven by the paper's Lyapunov
function (182)-(183), which is none of cdyn's tests: they stay "inconclusive".

Characteristic polynomials are compared symbolically, up to a nonzero constant factor:
both are normalized by their leading coefficient in lam. cdyn may parametrize a set
differently (Ex 11 + holonomic: by z instead of y). Its parametrization is therefore
substituted into the expected set's defining equations and into the expected polynomial,
which are written in the coordinates.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import h5py
import numpy as np
import pytest
import sympy as sp
from typer.testing import CliRunner

from cdyn.cli.main import app
from tests.helpers import PAPER_SPECS, read_result, write_spec

runner = CliRunner()

U = "conditionally unstable"
S = "conditionally stable"
A = "conditionally asymptotically stable"
I_ = "inconclusive"
SEVERITY = {U: 3, I_: 2, S: 1, A: 0}
# The names of the tests that prove a verdict (the document's `proof` field).
LINEARISATION = "linearisation (Main Result)"
LAGRANGE_DIRICHLET = "Lagrange-Dirichlet"
MORSE_BOTT = "Morse-Bott set stability"

LAM = sp.Symbol("lam")  # deliberately not real
NAMES = ["x", "y", "z", "x1", "x2", "x3", "theta"]
SYM = {n: sp.Symbol(n, real=True) for n in NAMES}
x, y, z, x1, x2, x3, theta = (SYM[n] for n in NAMES)
LOCALS = {**SYM, "lam": LAM, "pi": sp.pi}

SPEC_FILES = {
    "ex01": "ex01_nonautonomous_parabola.yaml",
    "ex06a": "ex06a_circulatory_line_of_equilibria.yaml",
    "ex08a": "ex08a_parabola_autonomous.yaml",
    "ex08b": "ex08b_paraboloid_ring.yaml",
    "ex09a": "ex09a_isolated_equilibrium.yaml",
    "ex09b": "ex09b_damped_linear.yaml",
    "ex09c": "ex09c_damped_nonlinear.yaml",
    "ex10a": "ex10a_line_of_equilibria.yaml",
    "ex10b": "ex10b_no_equilibria.yaml",
    "ex11": "ex11_nonholonomic.yaml",
    "ex11h": "ex11_with_holonomic.yaml",
    "ex12": "ex12_nine_lines.yaml",
}


# --- running cdyn ----------------------------------------------------------------------------
@cache
def _equilibria_stdout(path: str, sets: tuple[str, ...]) -> str:
    args = ["equilibria", path, "--json"]
    for item in sets:
        args += ["--set", item]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, (result.exit_code, result.stderr, result.stdout)
    return result.stdout


# The parameter values the expectations assume (the shipped ones), passed explicitly so that
# an edit of a shipped spec's values cannot silently change what is tested. Later --set
# items override earlier ones.
PINNED = {
    "ex06a": ("alpha=1",),
    "ex08a": ("k1=1", "k2=-1"),
    "ex08b": ("k1=2", "k2=-4", "k3=-4"),
    "ex09b": ("a_x=1", "a_y=-1", "a_z=2", "delta_x=0.5", "delta_y=-0.1", "delta_z=0.4",
              "alpha=1"),
    "ex09c": ("a_x=-1", "b_x=1", "a_y=1", "a_z=-1", "b_z=1", "delta_x=0.5", "delta_y=0.3",
              "delta_z=0.5", "alpha=0.8"),
    "ex12": ("k1=1", "k2=1", "k3=4", "c1=0.5", "c2=0.3", "c3=1"),
}


def equilibria(key_or_path, *sets: str) -> dict:
    if key_or_path in SPEC_FILES:
        path = PAPER_SPECS / SPEC_FILES[key_or_path]
        sets = PINNED.get(key_or_path, ()) + sets
    else:
        path = key_or_path
    return json.loads(_equilibria_stdout(str(path), tuple(sets)))


def parse(text: str) -> sp.Expr:
    return sp.parse_expr(text, local_dict=dict(LOCALS))


def exact(text: str) -> sp.Expr:
    """A --set value as an exact number ("0.5" -> 1/2, "-pi**2" -> -pi**2)."""
    try:
        return sp.Rational(text)
    except (TypeError, ValueError):
        return parse(text)


def mapping(s: dict) -> dict:
    """Coordinates -> expressions in the set's parameter (continuum) or exact values (point)."""
    if s["parametrization"]:
        return {SYM[k]: parse(v) for k, v in s["parametrization"].items()}
    if s["kind"] == "isolated":
        coords = [SYM[k] for k in s["point"]]
        if s["equations"]:
            sol = sp.solve([parse(e) for e in s["equations"]], coords, dict=True)
            assert len(sol) == 1, s["equations"]
            return sol[0]
        return {SYM[k]: sp.Float(v) for k, v in s["point"].items()}
    raise AssertionError(f"continuum without a parametrization: {s}")


def is_zero(expr) -> bool:
    expr = sp.sympify(expr)
    if sp.cancel(sp.together(sp.expand(expr))) == 0:
        return True
    expr = sp.simplify(expr)
    if expr == 0:
        return True
    return sp.simplify(sp.expand_trig(sp.trigsimp(expr))) == 0


def lam_coefficients(expr: sp.Expr) -> list:
    num, _ = sp.fraction(sp.together(expr))
    return sp.Poly(sp.expand(num), LAM).all_coeffs()


def assert_same_polynomial(got: sp.Expr, expected: sp.Expr) -> None:
    """Equal up to a nonzero factor free of lam (normalized by the leading coefficient)."""
    cg, ce = lam_coefficients(got), lam_coefficients(expected)
    assert len(cg) == len(ce), (got, expected)
    for a, b in zip(cg, ce, strict=True):
        assert is_zero(a / cg[0] - b / ce[0]), (got, expected)


def zero_multiplicity(expr: sp.Expr) -> int:
    k = 0
    for c in reversed(lam_coefficients(expr)):
        if not is_zero(c):
            break
        k += 1
    return k


# --- expected sets ---------------------------------------------------------------------------
@dataclass
class Want:
    """One expected equilibrium component.

    on: expressions in the coordinates that vanish on the component (they define it).
    poly: the expected characteristic polynomial in lam and the coordinates.
    regions: [(low, high, verdict)] in the coordinate `along` (None = -inf/+inf); None means
    the verdict is uniform (cdyn may then list no region or one covering everything).
    main_result: the Main Result's (linearisation's) verdict; None means the same as verdict.
    proof: the test that proves the verdict; None means the linearisation when it decides
    (main_result == verdict != inconclusive) and no proof for "inconclusive". A verdict that
    differs from the main result must name its proof.
    """

    kind: str
    dimension: int
    on: list
    poly: sp.Expr
    zero_roots: int
    verdict: str
    along: sp.Symbol | None = None
    regions: list | None = None
    main_result: str | None = None
    proof: str | None = None

    def expected_main_result(self) -> str:
        return self.verdict if self.main_result is None else self.main_result

    def expected_proof(self) -> str | None:
        if self.proof is not None:
            return self.proof
        assert self.verdict == self.expected_main_result(), "a theorem's verdict needs its proof"
        return None if self.verdict == I_ else LINEARISATION


def on_set(s: dict, want: Want) -> bool:
    if s["kind"] != want.kind or s["dimension"] != want.dimension:
        return False
    m = mapping(s)
    return all(is_zero(sp.sympify(e).xreplace(m)) for e in want.on)


def _endpoint(expr, param, value, side):
    """The coordinate value at a region endpoint of cdyn's parameter (limits at +-inf)."""
    if value is None:
        value = sp.oo if side == "high" else -sp.oo
        v = sp.limit(expr, param, value)
    else:
        v = expr.xreplace({param: sp.Float(value, 30)})
    v = sp.N(v, 30)
    return math.inf if v == sp.oo else -math.inf if v == -sp.oo else float(v)


def check_regions(s: dict, want: Want) -> None:
    if want.regions is None:
        for r in s["regions"]:
            assert r["verdict"] == want.verdict, s["regions"]
        if s["regions"]:
            assert s["regions"][0]["from"] is None and s["regions"][-1]["to"] is None
        return
    param = sp.Symbol(s["parameters"][0], real=True)
    coord = mapping(s)[want.along]
    got = []
    for r in s["regions"]:
        lo = _endpoint(coord, param, r["from"], "low")
        hi = _endpoint(coord, param, r["to"], "high")
        got.append((min(lo, hi), max(lo, hi), r["verdict"]))
    got.sort()
    exp = [(-math.inf if lo is None else float(lo), math.inf if hi is None else float(hi), v)
           for lo, hi, v in want.regions]
    assert [g[2] for g in got] == [e[2] for e in exp], (got, exp)
    # the expected regions are all decided by the linearisation or undecided
    for r in s["regions"]:
        assert r["proof"] == (None if r["verdict"] == I_ else LINEARISATION), s["regions"]
    for (glo, ghi, _), (elo, ehi, _) in zip(got, exp, strict=True):
        for g, e in ((glo, elo), (ghi, ehi)):
            if math.isinf(e):
                assert g == e, (got, exp)
            else:  # at least 8 significant digits
                assert abs(g - e) <= 1e-9 * max(1.0, abs(e)), (got, exp)


def check_doc(doc: dict, wants: list[Want]) -> None:
    """Every cdyn set is one expected component and every expected component is found."""
    sets = doc["sets"]
    assert len(sets) == len(wants), [(s["kind"], s["equations"]) for s in sets]
    unmatched = list(range(len(sets)))
    for want in wants:
        hits = [i for i in unmatched if on_set(sets[i], want)]
        assert len(hits) == 1, (want.on, [(sets[i]["equations"]) for i in unmatched])
        unmatched.remove(hits[0])
        s = sets[hits[0]]
        m = mapping(s)
        # cdyn's own defining equations hold on its parametrization.
        for e in s["equations"]:
            assert is_zero(parse(e).xreplace(m)), (e, m)
        if s["kind"] == "isolated":
            assert s["parameters"] == [] and s["parametrization"] is None
            for k, v in s["point"].items():
                assert v == pytest.approx(float(m[SYM[k]]), abs=1e-12)
        else:
            assert s["point"] is None and len(s["parameters"]) == s["dimension"]
        got_poly = parse(s["characteristic_polynomial"])
        assert_same_polynomial(got_poly, sp.sympify(want.poly).xreplace(m))
        assert s["zero_roots"] == want.zero_roots
        assert zero_multiplicity(got_poly) == want.zero_roots
        assert s["verdict"] == want.verdict, (s["verdict"], s["reason"])
        assert s["main_result"] == want.expected_main_result(), (s["main_result"], s["reason"])
        proof = want.expected_proof()
        assert s["proof"] == proof, (s["proof"], s["reason"])
        if proof is None:
            assert s["proofs"] == []
        else:
            assert s["proofs"][0] == proof
        check_regions(s, want)
        if s["regions"]:
            assert s["verdict"] == max((r["verdict"] for r in s["regions"]), key=SEVERITY.get)


def iso(pt: dict, poly, zeros: int, verdict: str, main_result: str | None = None,
        proof: str | None = None) -> Want:
    return Want("isolated", 0, [SYM[k] - v for k, v in pt.items()], poly, zeros, verdict,
                main_result=main_result, proof=proof)


# --- energy checks, from V on the constraint surface (sympy, independent of cdyn) ------------
def _lowest_term_1d(f: sp.Expr, s: sp.Symbol, s0) -> tuple[int, sp.Expr]:
    """(k, c): the lowest order k >= 1 with c = f^(k)(s0)/k! != 0 (f not constant)."""
    for k in range(1, 13):
        c = sp.simplify(sp.diff(f, s, k).subs(s, s0) / sp.factorial(k))
        if c != 0:
            return k, c
    raise AssertionError(f"{f} is constant to order 12 at {s}={s0}")


def strict_minimum_1d(f: sp.Expr, s: sp.Symbol, s0) -> bool:
    """Whether f has a strict local minimum at s0: its lowest nonvanishing derivative there
    is of even order and positive (f'(s0) = 0 is asserted: s0 is an equilibrium)."""
    k, c = _lowest_term_1d(f, s, s0)
    assert k >= 2, f"not a critical point: f' = {c}"
    return k % 2 == 0 and c > 0


def strict_minimum_2d(f: sp.Expr, a: sp.Symbol, b: sp.Symbol, a0, b0) -> bool:
    """Whether f(a, b) has a strict local minimum at (a0, b0).

    Positive definite Hessian: yes; a negative eigenvalue: no. A degenerate Hessian is
    decided only where the splitting lemma is explicit: a diagonal Hessian with one
    nondegenerate variable whose first derivative vanishes on the null axis (then that axis
    is the critical branch and f restricted to it decides), or a zero Hessian whose lowest
    homogeneous part is a positive constant times r^k in polar coordinates.
    """
    g = f.subs({a: a + a0, b: b + b0}, simultaneous=True)
    origin = {a: 0, b: 0}
    assert all(sp.simplify(sp.diff(g, v).subs(origin)) == 0 for v in (a, b))
    H = sp.hessian(g, (a, b)).subs(origin).applyfunc(sp.simplify)
    eig = [sp.simplify(e) for e in H.eigenvals(multiple=True)]
    if all(e > 0 for e in eig):
        return True
    if any(e < 0 for e in eig):
        return False
    if H != sp.zeros(2, 2):
        assert H[0, 1] == 0, H
        null, other = (a, b) if H[0, 0] == 0 else (b, a)
        assert sp.simplify(sp.diff(g, other).subs(other, 0)) == 0, g
        return strict_minimum_1d(g.subs(other, 0), null, 0)
    r, t = sp.symbols("r t", positive=True)
    polar = sp.expand(g.subs({a: r * sp.cos(t), b: r * sp.sin(t)}, simultaneous=True))
    k = min(sp.Poly(polar, r).monoms())[0]
    lowest = sp.simplify(polar.coeff(r, k))
    assert not lowest.has(t), lowest  # only radial lowest parts are decided here
    return k % 2 == 0 and lowest > 0


def morse_bott_minimum(f: sp.Expr, across: sp.Symbol, along: sp.Symbol, value) -> bool:
    """Whether the set across = value (all along) is a Morse-Bott minimum of f(across, along):
    f is constant along it, critical across it, and its second derivative across is positive
    everywhere on it."""
    on = f.subs(across, value)
    assert sp.simplify(sp.diff(on, along)) == 0, on  # f constant on the set
    assert sp.simplify(sp.diff(f, across).subs(across, value)) == 0
    second = sp.simplify(sp.diff(f, across, 2).subs(across, value))
    assert not second.has(along), second
    return second > 0


def energy_verdict(main_result: str, minimum: bool, theorem: str) -> tuple[str, str | None]:
    """(verdict, proof): the Main Result where it decides; else stable by ``theorem`` at a
    minimum (no forces besides the potential, so no theorem decides a non-minimum)."""
    if main_result != I_:
        return main_result, None
    return (S, theorem) if minimum else (I_, None)


# --- errors and output files -----------------------------------------------------------------
def test_time_dependent_spec_is_refused_with_exit_2():
    result = runner.invoke(app, ["equilibria", str(PAPER_SPECS / SPEC_FILES["ex01"]), "--json"])
    assert result.exit_code == 2
    assert result.stdout == ""
    assert result.stderr.strip()  # the reason, on stderr


def test_output_json_is_the_printed_document(tmp_path):
    out = tmp_path / "sub" / "eq.json"
    result = runner.invoke(app, ["equilibria", str(PAPER_SPECS / SPEC_FILES["ex10a"]), "--json",
                                 "-o", str(out)])
    assert result.exit_code == 0, result.stderr
    assert json.loads(out.read_text()) == json.loads(result.stdout)
    assert json.loads(result.stdout) == equilibria("ex10a")  # parameter-free


def test_output_h5_has_format_attribute_and_document(tmp_path):
    out = tmp_path / "eq.h5"
    result = runner.invoke(app, ["equilibria", str(PAPER_SPECS / SPEC_FILES["ex11"]), "-o",
                                 str(out)])
    assert result.exit_code == 0, result.stderr
    with h5py.File(out, "r") as f:
        fmt = f.attrs["format"]
        fmt = fmt.decode() if isinstance(fmt, bytes) else str(fmt)
        assert fmt == "cdyn.equilibria"
        doc = f.attrs.get("document")
        if doc is not None:
            doc = doc.decode() if isinstance(doc, bytes) else str(doc)
            assert json.loads(doc) == equilibria("ex11")


def test_document_shape():
    doc = equilibria("ex10a")
    assert set(doc) == {"spec", "n", "h", "u", "m", "sets", "notes"}
    assert (doc["spec"], doc["n"], doc["h"], doc["u"], doc["m"]) == ("ex10a", 3, 0, 1, 1)
    assert isinstance(doc["notes"], list) and all(isinstance(n, str) for n in doc["notes"])
    keys = {"kind", "dimension", "point", "equations", "parameters", "parametrization",
            "characteristic_polynomial", "zero_roots", "verdict", "proof", "proofs",
            "main_result", "reason", "regions", "lagrange_dirichlet", "theorems", "roots"}
    theorem_keys = {"theorem", "hypotheses_met", "conclusion", "detail", "eigenvalues",
                    "hypotheses", "regions", "drift_only"}
    for s in doc["sets"]:
        assert set(s) == keys
        for r in s["roots"]:  # a set classified at one point lists them, a line none
            assert set(r) == {"re", "im", "multiplicity"}
        for r in s["regions"]:
            assert set(r) == {"parameter", "from", "to", "verdict", "proof"}
        assert set(s["lagrange_dirichlet"]) == theorem_keys
        for th in s["theorems"]:
            assert set(th) == theorem_keys
            for hyp in th["hypotheses"]:
                assert set(hyp) == {"name", "met", "detail"}
    # Types and values on the one set, the line x = -1, y = -z: its worst stretch
    # (z < beta*) is unstable by the Main Result (a Hurwitz minor < 0, see
    # test_ex10a_line_and_beta_star), so the linearisation proves the verdict.
    (s,) = doc["sets"]
    assert s["main_result"] in (U, S, A, I_) and s["main_result"] == U
    assert isinstance(s["proof"], str) and s["proof"] == LINEARISATION
    assert isinstance(s["proofs"], list) and all(isinstance(p, str) for p in s["proofs"])
    assert s["proofs"][0] == s["proof"]
    for r in s["regions"]:
        assert r["proof"] is None or isinstance(r["proof"], str)
        assert r["proof"] == LINEARISATION  # both stretches are decided (U, then S)
    # no test beyond the Main Result applies: the constraint y_dot - z x_dot - z_dot has a
    # coefficient z (not a linear system), and there is no potential for the energy
    # theorems (a continuum is not an isolated point either)
    assert [th["theorem"] for th in s["theorems"]] == [
        "linear system", "Kelvin-Chetaev instability", "Kelvin-Tait-Chetaev",
        LAGRANGE_DIRICHLET, MORSE_BOTT]
    for th in s["theorems"]:
        assert th["hypotheses_met"] is False and th["conclusion"] is None
        assert isinstance(th["eigenvalues"], list) and isinstance(th["regions"], list)
        assert th["hypotheses"] and th["hypotheses"][-1]["met"] is False  # failed one last
        assert all(isinstance(h["met"], bool) and isinstance(h["name"], str)
                   for h in th["hypotheses"])
    assert s["lagrange_dirichlet"] == s["theorems"][3]


@pytest.mark.parametrize("k1,k2", [("1", "-1"), ("-1", "1")])
def test_lagrange_dirichlet_is_a_structured_field_and_the_reason_is_made_from_it(k1, k2):
    # Example 8A has a potential, no other forces and one holonomic constraint: the test
    # applies at each isolated point; the points where V is a strict minimum on the parabola
    # (V'' = -2 k2 > 0 at +-sqrt(-2 k2/k1) for (1, -1); the origin for (-1, 1)) are stable.
    doc = equilibria("ex08a", f"k1={k1}", f"k2={k2}")
    assert len(doc["sets"]) == 3
    for s in doc["sets"]:
        ld = s["lagrange_dirichlet"]
        assert ld["theorem"] == "Lagrange-Dirichlet" and ld["hypotheses_met"] is True
        at_origin = all(abs(v) < 1e-12 for v in s["point"].values())
        minimum = at_origin == (float(k2) > 0)
        assert ld["conclusion"] == ("stable" if minimum else None)
        assert (min(ld["eigenvalues"]) > 0) == minimum
        # the reason ends with the sentence made from the field
        assert s["reason"].endswith("; Lagrange-Dirichlet: " + ld["detail"])


def test_lagrange_dirichlet_not_applicable_adds_no_sentence():
    # Example 11 is nonholonomic (u = 1): the theorem's hypotheses do not hold
    doc = equilibria("ex11")
    for s in doc["sets"]:
        assert s["lagrange_dirichlet"]["hypotheses_met"] is False
        assert s["lagrange_dirichlet"]["conclusion"] is None
        assert "Lagrange-Dirichlet" not in s["reason"]


# --- Example 6A ------------------------------------------------------------------------------
def poly_6a(alpha):
    # Eq. (94) linearized at x = 1/alpha, z = alpha*y (hand + scratch sympy; the paper
    # gives no characteristic equation for 6A):
    #   lam^2 [(alpha^2 y^2 + 2) lam^4 + alpha y lam^2 + alpha^2 - alpha] / (alpha^2 y^2 + 2).
    # For alpha = 1 the constant term vanishes: 4 zero roots (> 2m = 2), and
    # mu = lam^2 = -y/(y^2 + 2) gives a real positive root for y < 0 and imaginary roots
    # for y > 0.
    return LAM**2 * ((alpha**2 * y**2 + 2) * LAM**4 + alpha * y * LAM**2 + alpha**2 - alpha)


def test_ex06a_line_x_eq_1_over_alpha_z_eq_alpha_y():
    doc = equilibria("ex06a")  # alpha = 1
    assert (doc["n"], doc["h"], doc["u"], doc["m"]) == (3, 0, 1, 1)
    check_doc(doc, [Want("continuum", 1, [x - 1, z - y], poly_6a(1), 4, U, along=z,
                         regions=[(None, 0, U), (0, None, I_)])])


@pytest.mark.parametrize("alpha", ["2", "-1", "0.5"])
def test_ex06a_other_alpha_unstable_everywhere(alpha):
    # alpha = 2, -1: alpha^2 - alpha > 0 and 1 - 4(alpha^2 - alpha) < 0, so the quadratic in
    # mu = lam^2 has complex roots for every y and one lam has Re > 0 all along the line.
    # alpha = 1/2: alpha^2 - alpha < 0, so one mu is real and positive for every y.
    a = sp.Rational(alpha)
    doc = equilibria("ex06a", f"alpha={alpha}")
    check_doc(doc, [Want("continuum", 1, [x - 1 / a, z - a * y], poly_6a(a), 2, U)])


# --- Example 8A ------------------------------------------------------------------------------
def potential_8a(k1, k2) -> sp.Expr:
    """V = (k1 x1^2 + k2 x2^2)/2 (Eq. 29) on the parabola x1 = x2^2/2, as a function of x2."""
    return (k1 * (x2**2 / 2) ** 2 + k2 * x2**2) / 2


def wants_8a(k1, k2):
    # Eq. (127) in the (x1, x2) coordinates: rest equations x2^2 (k1 x1 + k2) = 0,
    # x2 (k1 x1 + k2) = 0 on x1 = x2^2/2. Char. polynomial at x2 = s:
    # lam^2 [lam^2 + (k2 + 3 k1 s^2/2)/(1 + s^2)] (the printed form, verified at equilibria).
    # Where it has purely imaginary or zero roots the Main Result is inconclusive and the
    # verdict is proven by Lagrange-Dirichlet iff V on the parabola has a strict minimum
    # there (decided from V(x2) by sympy, to higher order when the second derivative is 0).
    k1, k2 = sp.Rational(k1), sp.Rational(k2)
    V = potential_8a(k1, k2)
    main = U if k2 < 0 else I_
    verdict, proof = energy_verdict(main, strict_minimum_1d(V, x2, 0), LAGRANGE_DIRICHLET)
    out = [iso({"x1": 0, "x2": 0}, LAM**2 * (LAM**2 + k2), 2, verdict, main, proof)]
    if k1 * k2 < 0:
        c = -2 * k1 * k2 / (k1 - 2 * k2)  # = (k2 + 3 k1 s^2/2)/(1 + s^2) at s^2 = -2 k2/k1
        for sgn in (1, -1):
            s0 = sgn * sp.sqrt(-2 * k2 / k1)
            main = U if c < 0 else I_
            verdict, proof = energy_verdict(main, strict_minimum_1d(V, x2, s0),
                                            LAGRANGE_DIRICHLET)
            out.append(iso({"x1": -k2 / k1, "x2": s0}, LAM**2 * (LAM**2 + c), 2, verdict,
                           main, proof))
    return out


@pytest.mark.parametrize("k1,k2", [("1", "-1"), ("-1", "1"), ("2", "-3"), ("0", "1")])
def test_ex08a_isolated_equilibria_both_sign_cases(k1, k2):
    # (1, -1), Fig. 4(b): the origin is unstable. The points +-sqrt(2) have purely imaginary
    # roots, so the Main Result is inconclusive; Lagrange-Dirichlet proves them conditionally
    # stable (the paper's (iii): V'' = -2 k2 > 0 on the parabola).
    # (-1, 1), Fig. 4(a): the Main Result is inconclusive at the origin; Lagrange-Dirichlet
    # proves it conditionally stable (the paper's (i): V'' = k2 > 0); the two points are
    # unstable. (0, 1): the origin alone, V = x2^2/2, stable by Lagrange-Dirichlet.
    doc = equilibria("ex08a", f"k1={k1}", f"k2={k2}")
    assert (doc["n"], doc["h"], doc["u"], doc["m"]) == (2, 1, 0, 1)
    wants = wants_8a(k1, k2)
    # the hand result: V(x2) = k1 x2^4/8 + k2 x2^2/2 has V'' = 3 k1 x2^2/2 + k2, i.e. k2 at
    # the origin and -2 k2 at x2^2 = -2 k2/k1; the sympy check above must agree with it
    k1r, k2r = sp.Rational(k1), sp.Rational(k2)
    for w in wants:
        s0 = sp.solve(w.on[1], x2)[0]
        hand = 3 * k1r * s0**2 / 2 + k2r
        assert w.verdict == (U if hand < 0 else S)
        assert w.main_result == (U if hand < 0 else I_)
    check_doc(doc, wants)


def test_ex08a_k1_k2_zero_whole_parabola():
    # (iv): k1 = k2 = 0, every point of the parabola is an equilibrium; lam^4: the Main
    # Result is inconclusive. V = 0, so the set is the whole constraint curve (dimension
    # n - m = 1, nothing across it) on which V is constant: a Morse-Bott minimum with an
    # empty normal space. Morse-Bott set stability proves it conditionally stable as a set
    # (the energy is T alone: a small velocity stays small, the position stays on the set).
    assert potential_8a(sp.Integer(0), sp.Integer(0)) == 0
    doc = equilibria("ex08a", "k1=0", "k2=0")
    check_doc(doc, [Want("continuum", 1, [x1 - x2**2 / 2], LAM**4, 4, S, main_result=I_,
                         proof=MORSE_BOTT)])


# regression: with k2 = 0 the symbolic solve once gave spurious equilibria or lost real ones
# (formerly a strict xfail)
def test_ex08a_k2_zero_origin_only():
    # (the same happens for k1 = -1, k2 = 0)
    # lam^4 (4 > 2m zero roots): the Main Result is inconclusive. V on the parabola is
    # x2^4/8: its second and third derivatives vanish at 0 and the fourth is 3 > 0, a
    # degenerate strict minimum, so Lagrange-Dirichlet (decided at fourth order) proves the
    # origin conditionally stable.
    V = potential_8a(sp.Integer(1), sp.Integer(0))
    assert _lowest_term_1d(V, x2, 0) == (4, sp.Rational(1, 8))
    assert strict_minimum_1d(V, x2, 0)
    doc = equilibria("ex08a", "k1=1", "k2=0")
    check_doc(doc, [iso({"x1": 0, "x2": 0}, LAM**4, 4, S, I_, LAGRANGE_DIRICHLET)])


# --- Example 8B ------------------------------------------------------------------------------
# Eq. (132) at rest: x2 (k1 x1 + k2 + (k2 - k3) x3^2) = 0, x3 (k1 x1 + k3 + (k3 - k2) x2^2) = 0,
# k1 x1 (x2^2 + x3^2) + k2 x2^2 + k3 x3^2 = 0, with x1 = (x2^2 + x3^2)/2 (Eq. 131).
# Char. polynomials (hand, from the reduced Lagrangian (134), and scratch Eq. (5)):
#   origin:                   lam^2 (lam^2 + k2)(lam^2 + k3)
#   (2) (0, +-s), s^2 = -2k3/k1: lam^2 (lam^2 + k2 - k3)(lam^2 - 2 k3/(1 + s^2))
#       (Hessian diag(k2 - k3, -2 k3) as printed; kinetic metric 1 + s^2 along x3)
#   (3) (+-s, 0), s^2 = -2k2/k1: lam^2 (lam^2 - 2 k2/(1 + s^2))(lam^2 + k3 - k2)
#   (4) k1 = k2 = 0, x3 = 0:     lam^4 (lam^2 + k3);  (5) k1 = k3 = 0, x2 = 0: lam^4 (lam^2 + k2)
#   (6) k1 = k2 = k3 = 0:        the whole paraboloid, lam^6
#   (7) ring rho^2 = -2k/k1:      lam^4 (lam^2 + k1 rho^2/(1 + rho^2))
# For (7) this agrees with the Jacobian after Eq. (143) once the sign of alpha is corrected
# (ERRATA: alpha = k1 rho^2/(1 + rho^2), so that J21 = -alpha). The printed alpha has the
# wrong sign. The reduced f1 of Eq. (133)/(7) is also misprinted (it lacks q2_dot^2, see
# ERRATA).
# Where the Main Result is inconclusive (purely imaginary or extra zero roots), the verdict
# is proven by Lagrange-Dirichlet at a strict minimum of V on the paraboloid (an isolated
# point) or by Morse-Bott set stability along a one-parameter set that is a Morse-Bott
# minimum of it; both are re-derived below from V(x2, x3) with sympy.
def potential_8b(k1, k2, k3) -> sp.Expr:
    """V = (k1 x1^2 + k2 x2^2 + k3 x3^2)/2 (Eq. 130) on x1 = (x2^2 + x3^2)/2 (Eq. 131)."""
    return (k1 * ((x2**2 + x3**2) / 2) ** 2 + k2 * x2**2 + k3 * x3**2) / 2


def _point_8b(k1, k2, k3, a0, b0, poly, zeros, main) -> Want:
    minimum = strict_minimum_2d(potential_8b(k1, k2, k3), x2, x3, a0, b0)
    verdict, proof = energy_verdict(main, minimum, LAGRANGE_DIRICHLET)
    return iso({"x1": (a0**2 + b0**2) / 2, "x2": a0, "x3": b0}, poly, zeros, verdict, main,
               proof)


def origin_8b(k1, k2, k3):
    poly = LAM**2 * (LAM**2 + k2) * (LAM**2 + k3)
    zeros = 2 + 2 * (k2 == 0) + 2 * (k3 == 0)
    return _point_8b(k1, k2, k3, 0, 0, poly, zeros, U if (k2 < 0 or k3 < 0) else I_)


def ring_8b(k1, k):
    rho2 = -2 * k / k1
    c = k1 * rho2 / (1 + rho2)
    main = U if c < 0 else I_
    # V in polar coordinates (r, t) of (x2, x3) with k2 = k3 = k: the ring is r = rho
    r, t = sp.symbols("r t", positive=True)
    V = potential_8b(k1, k, k).subs({x2: r * sp.cos(t), x3: r * sp.sin(t)}, simultaneous=True)
    verdict, proof = energy_verdict(main, morse_bott_minimum(V, r, t, sp.sqrt(rho2)),
                                    MORSE_BOTT)
    return Want("continuum", 1, [x2**2 + x3**2 - rho2, x1 - rho2 / 2],
                LAM**4 * (LAM**2 + c), 4, verdict, main_result=main, proof=proof)


def case2_8b(k1, k2, k3):
    s2 = -2 * k3 / k1
    c1, c2 = k2 - k3, -2 * k3 / (1 + s2)
    v = U if (c1 < 0 or c2 < 0) else I_
    return [_point_8b(k1, k2, k3, 0, sg * sp.sqrt(s2),
                      LAM**2 * (LAM**2 + c1) * (LAM**2 + c2), 2, v) for sg in (1, -1)]


def case3_8b(k1, k2, k3):
    s2 = -2 * k2 / k1
    c1, c2 = -2 * k2 / (1 + s2), k3 - k2
    v = U if (c1 < 0 or c2 < 0) else I_
    return [_point_8b(k1, k2, k3, sg * sp.sqrt(s2), 0,
                      LAM**2 * (LAM**2 + c1) * (LAM**2 + c2), 2, v) for sg in (1, -1)]


def axis_8b(k1, k2, k3, across, along, k_across):
    """Cases (4), (5): the parabola across = 0, x1 = along^2/2 with the factor
    lam^2 + k_across; a Morse-Bott minimum of V iff V is constant on it and convex across."""
    main = U if k_across < 0 else I_
    minimum = morse_bott_minimum(potential_8b(k1, k2, k3), across, along, 0)
    verdict, proof = energy_verdict(main, minimum, MORSE_BOTT)
    return Want("continuum", 1, [across, x1 - along**2 / 2], LAM**4 * (LAM**2 + k_across), 4,
                verdict, main_result=main, proof=proof)


def test_ex08b_fig6_ring_stable_plus_unstable_origin():
    # k1 = 2, k2 = k3 = -4: rho = 2, the ring lies at x1 = 2. Its roots are 0 (x4) and
    # +-i sqrt(8/5). The Main Result is inconclusive there; the paper proves stability in
    # (x, x_dot, theta_dot) by the Lyapunov function (143). cdyn proves the ring
    # conditionally stable as a set by Morse-Bott set stability: in polar coordinates V on
    # the paraboloid is V(r) = k1 r^4/8 + k r^2/2, free of the angle, with V'(2) = 0 and
    # V''(2) = 3 k1 rho^2/2 + k = 8 > 0. The origin is a saddle, lam^2 (lam^2 - 4)^2.
    doc = equilibria("ex08b")
    assert (doc["n"], doc["h"], doc["u"], doc["m"]) == (3, 1, 0, 1)
    k1, k = sp.Integer(2), sp.Integer(-4)
    ring = ring_8b(k1, k)
    assert (ring.verdict, ring.main_result, ring.proof) == (S, I_, MORSE_BOTT)
    check_doc(doc, [ring, origin_8b(k1, k, k)])
    ring = next(s for s in doc["sets"] if s["kind"] == "continuum")
    assert ring["parameters"] == ["theta"]  # a circle is parametrized by an angle
    m = mapping(ring)
    assert is_zero(m[x2] ** 2 + m[x3] ** 2 - 4) and m[x1] == 2


@pytest.mark.parametrize("k1,k", [("-2", "4"), ("2", "-3"), ("-1", "3/2")])
def test_ex08b_case7_ring_radius_sqrt_minus_2k_over_k1(k1, k):
    # k > 0, k1 < 0 (Fig. 8/9, k = 4, k1 = -2): the ring has the factor lam^2 - 8/5, a real
    # root sqrt(8/5) > 0, so it is unstable. The origin has roots +-2i: the Main Result is
    # inconclusive, and Lagrange-Dirichlet proves it conditionally stable (the Hessian of V
    # on the paraboloid is diag(k, k) > 0; the paper's (1)(a)). The stabilities flip.
    # (2, -3): the Fig. 6 situation with radius sqrt(3): the ring is conditionally stable by
    # Morse-Bott (V''(sqrt 3) = 3 k1 rho^2/2 + k = 6 > 0), the origin unstable. (-1, 3/2):
    # like Fig. 8/9, with radius sqrt(3).
    k1s, ks = sp.Rational(k1), sp.Rational(k)
    doc = equilibria("ex08b", f"k1={k1}", f"k2={k}", f"k3={k}", "rho=1")
    wants = [ring_8b(k1s, ks), origin_8b(k1s, ks, ks)]
    # the hand result: k > 0 gives an unstable ring and a stable origin, k < 0 the reverse
    stable_origin = ks > 0
    assert wants[1].verdict == (S if stable_origin else U)
    assert wants[0].verdict == (U if stable_origin else S)
    check_doc(doc, wants)


CASES_8B = {
    # (1) origin only (k1 k2 > 0, k1 k3 > 0): roots +-i, +-i sqrt(2): the Main Result is
    # inconclusive; Lagrange-Dirichlet proves the origin conditionally stable (Hessian of V on
    # the paraboloid diag(k2, k3) = diag(1, 2) > 0, the paper's (1)(a))
    "1": (("1", "1", "2"), lambda k1, k2, k3: [origin_8b(k1, k2, k3)]),
    # (2) (0, +-2) with k2 - k3 = 5 > 0, k3 < 0: the Main Result is inconclusive;
    # Lagrange-Dirichlet proves them conditionally stable (Hessian diag(k2 - k3, -2 k3) =
    # diag(5, 8) > 0); the origin is unstable (k3 < 0)
    "2": (("2", "1", "-4"), lambda k1, k2, k3: [origin_8b(k1, k2, k3),
                                                *case2_8b(k1, k2, k3)]),
    # (2) and (3) together, both unstable (k2 - k3 < 0 and -2 k2 < 0); the origin has
    # roots +-i, +-2i and Lagrange-Dirichlet proves it conditionally stable (diag(1, 4) > 0)
    "2+3": (("-2", "1", "4"), lambda k1, k2, k3: [origin_8b(k1, k2, k3),
                                                  *case2_8b(k1, k2, k3),
                                                  *case3_8b(k1, k2, k3)]),
    # (3) (+-sqrt(2), 0) with k3 - k2 > 0, k2 < 0: the Main Result is inconclusive;
    # Lagrange-Dirichlet proves them conditionally stable (Hessian diag(-2 k2, k3 - k2) =
    # diag(4, 3) > 0, the paper's (3)); the origin is unstable (k2 < 0)
    "3": (("2", "-2", "1"), lambda k1, k2, k3: [origin_8b(k1, k2, k3),
                                                *case3_8b(k1, k2, k3)]),
    # (4) k1 = k2 = 0: the parabola x3 = 0, x1 = x2^2/2 (the q2 axis); lam^4 (lam^2 + k3).
    # k3 = 1: the Main Result is inconclusive; V = k3 x3^2/2 is constant along the set and
    # convex across it, so Morse-Bott set stability proves it conditionally stable.
    "4": (("0", "0", "1"), lambda k1, k2, k3: [axis_8b(k1, k2, k3, x3, x2, k3)]),
    "4u": (("0", "0", "-1"), lambda k1, k2, k3: [axis_8b(k1, k2, k3, x3, x2, k3)]),
    # (5) k1 = k3 = 0: the q3 axis; V = k2 x2^2/2, conditionally stable by Morse-Bott
    "5": (("0", "1", "0"), lambda k1, k2, k3: [axis_8b(k1, k2, k3, x2, x3, k2)]),
    # (6) all zero: the whole paraboloid, a 2-dimensional set with all six roots zero. The
    # Main Result is inconclusive and so is the verdict: cdyn's Morse-Bott test covers
    # one-parameter sets only.
    "6": (("0", "0", "0"), lambda k1, k2, k3: [
        Want("continuum", 2, [x1 - (x2**2 + x3**2) / 2], LAM**6, 6, I_)]),
}
# What the sympy checks above must conclude, from the hand Hessians in the comments:
# the stable (S) and unstable (U) sets of each case.
VERDICTS_8B = {"1": [S], "2": [U, S, S], "2+3": [S, U, U, U, U], "3": [U, S, S], "4": [S],
               "4u": [U], "5": [S], "6": [I_]}


@pytest.mark.parametrize("case", list(CASES_8B))
def test_ex08b_cases_1_to_6(case):
    (k1, k2, k3), make = CASES_8B[case]
    wants = make(*(sp.Rational(v) for v in (k1, k2, k3)))
    assert [w.verdict for w in wants] == VERDICTS_8B[case]
    doc = equilibria("ex08b", f"k1={k1}", f"k2={k2}", f"k3={k3}", "rho=1")
    check_doc(doc, wants)


# regression: with k2 = k3 = 0 the symbolic solve once gave spurious equilibria or lost real
# ones (formerly a strict xfail)
def test_ex08b_case1_k1_only_origin_isolated():
    # lam^6: the Main Result is inconclusive. V on the paraboloid is k1 (x2^2 + x3^2)^2/8,
    # = k1 r^4/8 > 0 off the origin: a degenerate strict minimum, so Lagrange-Dirichlet
    # (decided at fourth order) proves the origin conditionally stable.
    want = origin_8b(sp.Integer(2), sp.Integer(0), sp.Integer(0))
    assert (want.verdict, want.main_result, want.proof) == (S, I_, LAGRANGE_DIRICHLET)
    doc = equilibria("ex08b", "k1=2", "k2=0", "k3=0", "rho=1")
    check_doc(doc, [want])


# regression: with k2 = 0, k3 = 1 the symbolic solve once gave spurious equilibria or lost
# real ones (formerly a strict xfail)
def test_ex08b_case1b_origin_only():
    # lam^4 (lam^2 + 1): the Main Result is inconclusive. V = k1 (x2^2 + x3^2)^2/8 + x3^2/2:
    # its Hessian diag(0, 1) is degenerate along x2; dV/dx3 vanishes on x3 = 0, so the
    # splitting lemma reduces V to V(x2, 0) = x2^4/4, a strict minimum at fourth order.
    # Lagrange-Dirichlet proves the origin conditionally stable.
    want = origin_8b(sp.Integer(2), sp.Integer(0), sp.Integer(1))
    assert (want.verdict, want.main_result, want.proof) == (S, I_, LAGRANGE_DIRICHLET)
    doc = equilibria("ex08b", "k1=2", "k2=0", "k3=1", "rho=1")
    check_doc(doc, [want])


# --- Example 9A ------------------------------------------------------------------------------
def test_ex09a_single_isolated_equilibrium_lam6():
    # Eq. (150) at rest: x'' = r2/(1 + r2^2), y'' = r2^2/(1 + r2^2) with r2 = x^2 + y^2 + z^2,
    # z'' = 0. The only real zero is the origin. There are no linear terms, so the
    # polynomial is lam^6. That is 6 > 2m = 2 zero roots: inconclusive (the paper shows
    # instability from z = c + r t).
    doc = equilibria("ex09a")
    check_doc(doc, [iso({"x": 0, "y": 0, "z": 0}, LAM**6, 6, I_)])


# --- Example 9B ------------------------------------------------------------------------------
def poly_9b(ax, dx, az, dz):
    return LAM**2 * (LAM**2 + dx * LAM + ax) * (LAM**2 + dz * LAM + az)


@pytest.mark.parametrize("sets,params,verdict", [
    ((), (1, sp.Rational(1, 2), 2, sp.Rational(2, 5)), S),  # shipped: a_y, delta_y < 0
    (("delta_x=-0.5",), (1, -sp.Rational(1, 2), 2, sp.Rational(2, 5)), U),
    (("a_x=3", "a_z=0.5", "a_y=1", "delta_y=0.1"), (3, sp.Rational(1, 2), sp.Rational(1, 2),
                                                      sp.Rational(2, 5)), S),
])
def test_ex09b_line_x_eq_z_eq_0(sets, params, verdict):
    # Eq. (153) at rest: x'' = -(a_x x + a_y y z)/(1 + z^2), y'' = z x'', z'' = -a_z z, so
    # z = 0 and then x = 0, with y free. The polynomial is
    # lam^2 (lam^2 + d_x lam + a_x)(lam^2 + d_z lam + a_z), free of a_y and d_y.
    doc = equilibria("ex09b", *sets)
    check_doc(doc, [Want("continuum", 1, [x, z], poly_9b(*params), 2, verdict)])


# --- Example 9C ------------------------------------------------------------------------------
def poly_9c(p):
    # (157)-(158) with f = sin (verified with scratch Eq. (5) at any point of (156)):
    # lam^2 [lam^2 + d_z lam + g1][lam^2 + (g2/D) lam + g3/D], D = 1 + alpha^2 sin(z)^2,
    # g1 = a_z + 3 b_z z^2, g2 = d_x + alpha^2 d_y sin(z)^2, g3 = a_x + 3 b_x x^2
    # + alpha^2 a_y sin(z)^2.
    s2 = sp.sin(z) ** 2
    D = 1 + p["alpha"] ** 2 * s2
    g1 = p["a_z"] + 3 * p["b_z"] * z**2
    g2 = p["delta_x"] + p["alpha"] ** 2 * p["delta_y"] * s2
    g3 = p["a_x"] + 3 * p["b_x"] * x**2 + p["alpha"] ** 2 * p["a_y"] * s2
    return LAM**2 * (LAM**2 + p["delta_z"] * LAM + g1) * (LAM**2 + g2 / D * LAM + g3 / D)


P9C = {k: sp.Rational(v) for k, v in {  # the shipped values
    "a_x": "-1", "b_x": "1", "a_y": "1", "a_z": "-1", "b_z": "1", "delta_x": "1/2",
    "delta_y": "3/10", "delta_z": "1/2", "alpha": "4/5"}.items()}


def line_9c(p, x0, z0):
    """A line x = x0, z = z0 (f(z0) = 0); quadratic factors stable iff all coefficients > 0."""
    g1 = p["a_z"] + 3 * p["b_z"] * z0**2
    g3 = p["a_x"] + 3 * p["b_x"] * x0**2
    ok = all(c > 0 for c in (p["delta_z"], g1, p["delta_x"], g3))
    return Want("continuum", 1, [x - x0, z - z0], poly_9c(p), 2, S if ok else U)


def wants_9c_2c(p):
    """z = 0 lines (f(0) = 0) and, for a_z b_z < 0, the curves (166) at z* = +-sqrt(-a_z/b_z)."""
    x_roots = [sp.Integer(0)]
    if p["a_x"] * p["b_x"] < 0:
        x_roots += [sp.sqrt(-p["a_x"] / p["b_x"]), -sp.sqrt(-p["a_x"] / p["b_x"])]
    wants = [line_9c(p, x0, 0) for x0 in x_roots]
    zstar = sp.sqrt(-p["a_z"] / p["b_z"])
    for z0 in (zstar, -zstar):
        assert sp.sin(z0) != 0  # case (2c)
        # g1 = -2 a_z, g2 = d_x + alpha^2 d_y sin(z*)^2, g3 = A + 3 b_x x^2 with
        # A = a_x + alpha^2 a_y sin(z*)^2 (the four bullets of (1c)/(2c))
        assert p["delta_z"] > 0 and -2 * p["a_z"] > 0
        assert p["delta_x"] + p["alpha"] ** 2 * p["delta_y"] * sp.sin(z0) ** 2 > 0
        big_a = p["a_x"] + p["alpha"] ** 2 * p["a_y"] * sp.sin(z0) ** 2
        curve = x * (p["a_x"] + p["b_x"] * x**2) + p["alpha"] * p["a_y"] * sp.sin(z0) * y
        if p["b_x"] > 0 and big_a > 0:
            verdict, regions = S, None
        elif p["b_x"] < 0 and big_a < 0:
            verdict, regions = U, None
        else:
            h = float(sp.sqrt(-big_a / (3 * p["b_x"])).evalf(30))
            inner, outer = (U, S) if p["b_x"] > 0 else (S, U)
            verdict, regions = U, [(None, -h, outer), (-h, h, inner), (h, None, outer)]
        wants.append(Want("continuum", 1, [z - z0, curve], poly_9c(p), 2, verdict, along=x,
                          regions=regions))
    return wants


@pytest.mark.parametrize("sets", [
    (),                      # shipped: b_x > 0, A = -0.547 <= 0: stable for |x| > h
    ("a_x=1", "b_x=1"),      # b_x > 0, A > 0: every point of the curves stable
    ("a_x=-1", "b_x=-1"),    # b_x < 0, A < 0: every point unstable
    ("a_x=1", "b_x=-1"),     # b_x < 0, A >= 0: stable for |x| < h (lines x = +-1 at z = 0)
    ("a_y=-2",),             # b_x > 0, A = -1.906: h = 0.79715
])
def test_ex09c_case_2c_curves_and_z0_lines(sets):
    # Shipped: a_x = -1, b_x = 1, a_z = -1, b_z = 1, alpha = 0.8, f = sin.
    # z = 0 (f(0) = 0): lines x in {0} or {0, +-sqrt(-a_x/b_x)} (cases 1a/1b), all unstable
    # since g1 = a_z < 0. At z = +-1 (f(+-1) != 0, case 2c) the curves are
    # y = -x (a_x + b_x x^2)/(alpha a_y sin(z*)) with g1 = -2 a_z = 2 > 0. Their stability
    # follows the sign of g3 = A + 3 b_x x^2, so the boundary is
    # h = sqrt(-A/(3 b_x)) = 0.4269398912824905... for the shipped values.
    # (The paper's last bullet of (2c) writes h_0 where h_i is meant.)
    p = dict(P9C)
    for item in sets:
        k, v = item.split("=")
        p[k] = exact(v)
    if not sets:
        h = float(sp.sqrt((1 - p["alpha"] ** 2 * sp.sin(1) ** 2) / 3).evalf(30))
        assert h == pytest.approx(0.42693989128249050517, rel=1e-15)
    check_doc(equilibria("ex09c", *sets), wants_9c_2c(p))


@pytest.mark.parametrize("name,sets,lines", [
    # (1a): a_x b_x > 0, a_z b_z > 0: only the line x = z = 0; stable when d_z, a_z, d_x, a_x > 0
    ("1a", ("a_x=1", "a_z=1"), [(0, 0)]),
    ("1a-unstable", ("a_x=1", "a_z=1", "delta_z=-0.5"), [(0, 0)]),
    # (1b): a_x b_x < 0: the lines x = +-1 (g3 = -2 a_x = 2 > 0) are stable; x = 0 is unstable
    ("1b", ("a_x=-1", "a_z=1"), [(0, 0), (1, 0), (-1, 0)]),
    # (2a): a_z = -pi^2, b_z = 1, so z* = +-pi with f(z*) = sin(+-pi) = 0: the lines x = 0,
    # z = +-pi are stable (g1 = -2 a_z > 0, a_x > 0); the line z = 0 is unstable (a_z < 0)
    ("2a", ("a_x=1", "a_z=-pi**2"), [(0, 0), (0, sp.pi), (0, -sp.pi)]),
])
def test_ex09c_cases_1a_1b_2a(name, sets, lines):
    p = dict(P9C)
    for item in sets:
        k, v = item.split("=")
        p[k] = exact(v)
    doc = equilibria("ex09c", *sets)
    check_doc(doc, [line_9c(p, x0, z0) for x0, z0 in lines])
    verdicts = {(x0, z0): line_9c(p, x0, z0).verdict for x0, z0 in lines}
    if name == "1a":
        assert verdicts == {(0, 0): S}
    if name == "1b":
        assert verdicts == {(0, 0): U, (1, 0): S, (-1, 0): S}
    if name == "2a":
        assert verdicts == {(0, 0): U, (0, sp.pi): S, (0, -sp.pi): S}


# --- Example 10 ------------------------------------------------------------------------------
BETA_STAR = 3.5678894233545499546  # real root of 2 b^3 - 7 b^2 + 4 b - 16 (Eq. 170)


def test_ex10a_line_and_beta_star():
    # Corrected Eq. (167): y'' = -x - y_dot (ERRATA). At rest (Eq. 168):
    # x z - 2 y - z = 0, x z^2 + x - y z + 1 = 0, x + y z + z^2 + 1 = 0, so x = -1, y = -z.
    # The polynomial (169) at z = beta, D = beta^2 + 2, is lam^2 p(lam). Its Hurwitz minors are
    # a1 = 2, H2 = (2 b^2 + b + 4)/D > 0 and H3 = (2 b^3 - 7 b^2 + 4 b - 16)/D^2, with
    # a3 = b/D. So the line is stable for b > beta* and unstable below; for b <= 0 it has
    # a3 <= 0 or p(lam) = lam^4 + 2 lam^3 + lam^2 + 1 (Re root 0.30024 at b = 0).
    b = sp.Symbol("b", real=True)
    root = sp.Poly(2 * b**3 - 7 * b**2 + 4 * b - 16, b).real_roots()
    assert len(root) == 1 and float(root[0].evalf(25)) == pytest.approx(BETA_STAR, rel=1e-16)
    D = z**2 + 2
    p = LAM**4 + 2 * LAM**3 + (1 + z / D) * LAM**2 + z / D * LAM + 2 / D
    doc = equilibria("ex10a")
    check_doc(doc, [Want("continuum", 1, [x + 1, y + z], LAM**2 * p, 2, U, along=z,
                         regions=[(None, BETA_STAR, U), (BETA_STAR, None, S)])])


def test_ex10b_no_equilibria():
    # psi = y_dot - z x_dot - z_dot^2: at rest z'' = -1 whatever the reading of (167)/(171).
    doc = equilibria("ex10b")
    assert (doc["n"], doc["h"], doc["u"], doc["m"]) == (3, 0, 1, 1)
    assert doc["sets"] == []


# --- Example 11 ------------------------------------------------------------------------------
Y_B = 8 * (1 + math.sqrt(1 + 1 / 56))  # 16.07111250961459...


def test_ex11_z_axis_and_line_L():
    # K acts on positions (ERRATA, Eq. 99); Eq. (101) with y_dot z_dot. At rest:
    # y^2 (7x + 14y + 8z - 1) = 0, x = 0, y (7x + 14y + 8z - 1) = 0, so (172): the z-axis
    # and L: x = 0, z = 1/8 - 7y/4. On L the polynomial is (173): lam^2 [lam^4 + g1 lam^2 + g2],
    # g1 = y (8 + 7y)/(1 + y^2), g2 = 14 y^2/(1 + y^2). The roots mu = lam^2 are both real and
    # negative (lam purely imaginary) iff g1 > 0, g2 > 0 and g1^2 - 4 g2 >= 0. The last
    # condition is 7y^2 - 112y - 8 <= 0, i.e. y in [8 - 8 sqrt(1 + 1/56), 8 + 8 sqrt(1 + 1/56)].
    # So D = (-inf, 0) U (8(1 + sqrt(1 + 1/56)), inf) is unstable and (0, 16.0711...) is
    # inconclusive (the red stretch of Fig. 10). On the z-axis all six roots are zero.
    assert Y_B == pytest.approx(8 + 2 * math.sqrt(798) / 7, rel=1e-15)
    g1 = y * (8 + 7 * y) / (1 + y**2)
    g2 = 14 * y**2 / (1 + y**2)
    doc = equilibria("ex11")
    check_doc(doc, [
        Want("continuum", 1, [x, y], LAM**6, 6, I_),
        Want("continuum", 1, [x, z - sp.Rational(1, 8) + sp.Rational(7, 4) * y],
             LAM**2 * (LAM**4 + g1 * LAM**2 + g2), 2, U, along=y,
             regions=[(None, 0, U), (0, Y_B, I_), (Y_B, None, U)]),
    ])


def test_ex11_with_holonomic_hyperbola_and_D1():
    # phi = 15y + 8z, psi = x_dot - y z_dot (Eq. 174); m = 2. At rest, with z = -15y/8, the
    # rows reduce to 8x + 15y(7x - y) - 15y = 0 (177), i.e. x = 15y(1 + y)/(8 + 105y). The
    # polynomial is (178): lam^4 [lam^2 + c(y)],
    # c = ((8 + 105y)^3 + 6208)/(7(289 + 225y^2)(8 + 105y)).
    # c < 0 iff y in D1 = (-4(2 + 97^(1/3))/105, -8/105), where it is unstable. Elsewhere the
    # roots are purely imaginary: the Main Result is inconclusive, and so is the verdict
    # (the spec has no potential, so none of cdyn's energy theorems applies); the paper
    # proves those stretches stable by the Lyapunov function of (182)-(183), which cdyn does
    # not construct. cdyn may parametrize by z; the comparison goes through the coordinates.
    # (The spec's header comment gives D1's lower end as -0.2633; it is -0.2512267.)
    y_lo = -4 * (2 + 97 ** (1 / 3)) / 105
    assert y_lo == pytest.approx(-0.25122670065550627833, rel=1e-14)
    y_pole = -8 / 105
    c = ((8 + 105 * y) ** 3 + 6208) / (7 * (289 + 225 * y**2) * (8 + 105 * y))
    doc = equilibria("ex11h")
    assert (doc["n"], doc["h"], doc["u"], doc["m"]) == (3, 1, 1, 2)
    check_doc(doc, [Want("continuum", 1, [15 * y + 8 * z, x * (8 + 105 * y) - 15 * y * (1 + y)],
                         LAM**4 * (LAM**2 + c), 4, U, along=y,
                         regions=[(None, y_lo, I_), (y_lo, y_pole, U), (y_pole, None, I_)])])


# --- Example 12 ------------------------------------------------------------------------------
def wants_12(k1, k2, k3, c1, c3):
    # Corrected Eq. (184) (-c3 x3_dot, ERRATA); psi = x2_dot - (x3_dot^2 - x1_dot^2)/2.
    # At rest: x1 (x1^2 - k1) = 0, 0, x3 (x3^2 - k3) = 0, so nine lines parallel to x2 (C5).
    # (188): lam^2 [lam^2 + (c1 - k2 x2 + x1 x3) lam + k1 - 3x1^2]
    #              [lam^2 + (c3 + k2 x2 - x1 x3) lam + k3 - 3x3^2]
    # (verified on all nine lines). Off the x2-axis one constant term is -2 k1 or -2 k3 < 0,
    # so those lines are unstable everywhere. On the x2-axis the line is stable iff
    # -c3/k2 < x2 < c1/k2.
    out = []
    for a in (0, sp.sqrt(k1), -sp.sqrt(k1)):
        for b in (0, sp.sqrt(k3), -sp.sqrt(k3)):
            poly = LAM**2 * (LAM**2 + (c1 - k2 * x2 + a * b) * LAM + k1 - 3 * a**2) * (
                LAM**2 + (c3 + k2 * x2 - a * b) * LAM + k3 - 3 * b**2)
            if a == 0 and b == 0:
                lo, hi = float(-c3 / k2), float(c1 / k2)
                out.append(Want("continuum", 1, [x1, x3], poly, 2, U, along=x2,
                                regions=[(None, lo, U), (lo, hi, S), (hi, None, U)]))
            else:
                out.append(Want("continuum", 1, [x1 - a, x3 - b], poly, 2, U))
    return out


@pytest.mark.parametrize("sets,params", [
    ((), (1, 1, 4, sp.Rational(1, 2), 1)),  # shipped: stable stretch -1 < x2 < 0.5
    (("k1=2", "k2=2", "k3=3", "c1=1", "c3=0.5", "c2=-0.3"), (2, 2, 3, 1, sp.Rational(1, 2))),
])
def test_ex12_nine_lines_stable_stretch(sets, params):
    # c2 < 0 in the second case: the paper notes that c2 does not enter (189).
    k1, k2, k3, c1, c3 = (sp.sympify(v) for v in params)
    doc = equilibria("ex12", *sets)
    assert len(doc["sets"]) == 9
    check_doc(doc, wants_12(k1, k2, k3, c1, c3))


# --- beyond the paper: a damped holonomic system (u = 0) -------------------------------------
DAMPED_8A = """
cdyn: 1
name: damped8a
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, c: 0.5}
forces: ["-k1*x1 - c*x1_dot", "-k2*x2 - c*x2_dot"]
constraints:
  holonomic: ["x1 - x2**2/2"]
"""


def test_damped_parabola_is_conditionally_asymptotically_stable(tmp_path):
    # Example 8A with the damping -c q_dot (scratch Eq. (5)): at (1, +-sqrt(2))
    # lam^2 (lam^2 + c lam + 2/3); at the origin lam^2 (lam^2 + c lam - 1). With u = 0 and
    # two roots with Re < 0 plus 2m = 2 zero roots, the points are conditionally
    # asymptotically stable.
    path = tmp_path / "damped8a.yaml"
    path.write_text(DAMPED_8A)
    c = sp.Rational(1, 2)
    doc = equilibria(path)
    check_doc(doc, [
        iso({"x1": 0, "x2": 0}, LAM**2 * (LAM**2 + c * LAM - 1), 2, U),
        iso({"x1": 1, "x2": sp.sqrt(2)}, LAM**2 * (LAM**2 + c * LAM + sp.Rational(2, 3)), 2, A),
        iso({"x1": 1, "x2": -sp.sqrt(2)}, LAM**2 * (LAM**2 + c * LAM + sp.Rational(2, 3)), 2, A),
    ])


# --- Monte Carlo: `cdyn run` near a stable and an unstable equilibrium ------------------------
MC_9B = """
cdyn: 1
name: mc9b
coordinates: [x, y, z]
parameters: {{a_x: 1, a_y: -1, a_z: 2, delta_x: 0.5, delta_y: -0.1, delta_z: 0.4}}
forces: ["-a_x*x - delta_x*x_dot", "-a_y*y - delta_y*y_dot", "-a_z*z - delta_z*z_dot"]
constraints:
  nonholonomic: ["y_dot - z*x_dot"]
initial:
  q: {{x: {x0}, y: {y0}, z: {z0}}}
  q_dot: {{x: {p0}, z: {r0}}}
simulate: {{t_end: 60, rtol: 1e-10, atol: 1e-14}}
output: {{samples: 601}}
"""

MC_10A = """
cdyn: 1
name: mc10a
coordinates: [x, y, z]
forces: ["y - x_dot", "-x - y_dot", "-1 - z_dot"]
constraints:
  nonholonomic: ["y_dot - z*x_dot - z_dot"]
initial:
  q: {{x: {x0}, y: {y0}, z: {z0}}}
  q_dot: {{x: {p0}, z: {r0}}}
simulate: {{t_end: 40, rtol: 1e-11, atol: 1e-15}}
output: {{samples: 401}}
"""

MC_12 = """
cdyn: 1
name: mc12
coordinates: [x1, x2, x3]
parameters: {{k1: 1, k2: 1, k3: 4, c1: 0.5, c2: 0.3, c3: 1}}
forces:
  - "-k1*x1 - c1*x1_dot + x1**3"
  - "-k2*x2 - c2*x2_dot + x1*x3"
  - "-k3*x3 - c3*x3_dot + x3**3"
constraints:
  nonholonomic: ["x2_dot - (x3_dot**2 - x1_dot**2)/2"]
initial:
  q: {{x1: {a}, x2: {b}, x3: {c}}}
  q_dot: {{x1: {p}, x3: {r}}}
simulate: {{t_end: {t_end}, rtol: 1e-11, atol: 1e-15}}
output: {{samples: 301}}
"""


def run_spec(tmp_path: Path, name: str, text: str) -> dict:
    spec = write_spec(tmp_path, text, f"{name}.yaml")
    out = tmp_path / f"{name}.h5"
    result = runner.invoke(app, ["run", str(spec), "-o", str(out), "--quiet"])
    assert result.exit_code == 0, (result.stdout, result.stderr)
    return read_result(out)


def test_monte_carlo_ex09b_stable_line_attracts(tmp_path):
    # Conditionally stable (Main Result 3b): motions on C near L tend to a nearby point of L.
    # The slowest decay rate is 0.2 (lam^2 + 0.4 lam + 2), so e^(-0.2*60) ~ 6e-6.
    rng = np.random.default_rng(12345)
    for k in range(3):
        y0 = [-1.0, 0.5, 2.0][k]
        x0, z0, p0, r0 = rng.uniform(-1e-3, 1e-3, 4)
        d = run_spec(tmp_path, f"s{k}", MC_9B.format(x0=x0, y0=y0, z0=z0, p0=p0, r0=r0))
        q, v = d["q"], d["q_dot"]
        # consistent initial data: y_dot = z x_dot was solved
        assert v[0, 1] == pytest.approx(z0 * p0, abs=1e-15)
        dist = np.hypot(q[:, 0], q[:, 2])
        speed = np.linalg.norm(v, axis=1)
        start = max(np.hypot(x0, z0), np.linalg.norm(v[0]))
        assert np.max(np.maximum(dist, speed)) < 20 * start  # stays near L
        assert dist[-1] < 1e-3 * start and speed[-1] < 1e-3 * start  # converges to L
        assert abs(q[-1, 1] - y0) < 1e-4  # ... at a nearby point (y moves by O(start^2))
        assert np.max(np.abs(q[:, 1] - y0)) < 1e-4


def test_monte_carlo_ex12_stable_stretch_attracts(tmp_path):
    # x2 = 0 on the x2-axis: factors lam^2 + 0.5 lam + 1 and lam^2 + lam + 4 (Eq. 189).
    rng = np.random.default_rng(7)
    a, c, p, r = rng.uniform(-1e-4, 1e-4, 4)
    d = run_spec(tmp_path, "s12", MC_12.format(a=a, b=0.0, c=c, p=p, r=r, t_end=40))
    q, v = d["q"], d["q_dot"]
    assert v[0, 1] == pytest.approx((r**2 - p**2) / 2, abs=1e-15)
    dist = np.hypot(q[:, 0], q[:, 2])
    start = max(np.hypot(a, c), np.hypot(p, r))
    assert np.max(dist) < 20 * start
    assert dist[-1] < 1e-3 * start and np.linalg.norm(v[-1]) < 1e-3 * start
    assert abs(q[-1, 1]) < 1e-6  # x2 moves only at second order


def test_monte_carlo_ex10a_z0_unstable(tmp_path):
    # (-1, 0, 0) on L with beta = 0: p(lam) = lam^4 + 2 lam^3 + lam^2 + 1 has the roots
    # 0.30024 +- 0.62481 i, so a 1e-6 perturbation grows by ~e^(0.3*40) ~ 1.6e5.
    rng = np.random.default_rng(99)
    for k in range(2):
        dx, dy, dz = rng.uniform(-1e-6, 1e-6, 3)
        d = run_spec(tmp_path, f"u{k}", MC_10A.format(x0=-1 + dx, y0=dy, z0=dz, p0=0.0, r0=0.0))
        q, v = d["q"], d["q_dot"]
        dist = np.maximum(np.hypot(q[:, 0] + 1, (q[:, 1] + q[:, 2]) / math.sqrt(2)),
                          np.linalg.norm(v, axis=1))
        assert dist[-1] >= 100 * dist[0], (dist[0], dist[-1])


def test_monte_carlo_ex12_x2_eq_2_unstable(tmp_path):
    # x2 = 2 on the x2-axis: lam^2 - 1.5 lam + 1 has roots 0.75 +- 0.66 i. Over 12 s a 1e-6
    # perturbation grows by ~e^9 ~ 8e3. This is well before the cubic terms blow up.
    rng = np.random.default_rng(3)
    a, c = rng.uniform(-1e-6, 1e-6, 2)
    d = run_spec(tmp_path, "u12", MC_12.format(a=a, b=2.0, c=c, p=0.0, r=0.0, t_end=12))
    q, v = d["q"], d["q_dot"]
    dist = np.maximum(np.hypot(q[:, 0], q[:, 2]), np.linalg.norm(v, axis=1))
    assert dist[-1] >= 100 * dist[0], (dist[0], dist[-1])
