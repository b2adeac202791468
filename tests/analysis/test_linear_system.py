"""Exact verdicts of linear systems (proof "linear system"): a linear system is its own
linearisation, stable exactly when no root has a positive real part and every root on
the imaginary axis (zero included) is semisimple (the paper's Remark 1).

Each expectation is derived here by hand (in the comments) and checked with an
independent exact computation: sympy's Jordan form of the first-order matrix, built in
the test from the equations of motion written out by hand (not from cdyn's model)."""

from __future__ import annotations

import textwrap

import sympy as sp

from cdyn.engine.analysis.classify import analyze, format_table
from cdyn.engine.spec.document import load_spec_text

U, S, A, I_ = ("conditionally unstable", "conditionally stable",
               "conditionally asymptotically stable", "inconclusive")
LIN, LINEAR = "linearisation (Main Result)", "linear system"


def sets_of(text: str) -> list[dict]:
    doc, _ = analyze(load_spec_text(textwrap.dedent(text)))
    return doc["sets"]


def linear_result(s: dict) -> dict:
    return next(t for t in s["theorems"] if t["theorem"] == LINEAR)


def jordan_blocks(J: sp.Matrix) -> list[tuple[sp.Expr, int]]:
    """(eigenvalue, block size) of each Jordan block of the exact matrix J (sympy)."""
    _, form = J.jordan_form()
    blocks, i = [], 0
    while i < form.rows:
        size = 1
        while i + size < form.rows and form[i + size - 1, i + size] == 1:
            size += 1
        blocks.append((form[i, i], size))
        i += size
    return blocks


def first_order(Jq: list, Jv: list) -> sp.Matrix:
    """[[0, I], [Jq, Jv]] for q_ddot = Jq q + Jv q_dot (written out by hand)."""
    Jq, Jv = sp.Matrix(Jq), sp.Matrix(Jv)
    n = Jq.rows
    return sp.Matrix(sp.BlockMatrix([[sp.zeros(n), sp.eye(n)], [Jq, Jv]]))


ROTATING = """
cdyn: 1
name: rotating_oscillator
coordinates: [x, y]
parameters: {{m: 1, k: 1, W: {W}}}
mass: [m, m]
forces: ["m*W**2*x + 2*m*W*y_dot - k*x", "m*W**2*y - 2*m*W*x_dot - k*y"]
initial: {{q: {{x: 0.1, y: 0}}, q_dot: {{x: 0, y: 0}}}}
simulate: {{t_end: 1}}
"""


def test_oscillator_in_a_frame_turning_faster_than_its_frequency_is_stable():
    # In the frame turning at W: centrifugal m W^2 (x, y), Coriolis 2 m W (y_dot, -x_dot),
    # spring -k (x, y). With z = x + i y: z'' = -2 i W z' + (W^2 - w0^2) z, w0^2 = k/m;
    # z = e^(lam t): lam^2 + 2 i W lam + (w0^2 - W^2) = 0, lam = i(-W +- w0); z-bar gives
    # the conjugates: lam = +-i(W +- w0) = +-2i, +-4i for W = 3, w0 = 1: four distinct
    # roots on the axis, so semisimple: stable (it is the inertial oscillation seen from
    # the turning frame). V - T0 = (k - m W^2) r^2 / 2 is a maximum: gyroscopically
    # stabilised; the Main Result is undecided (purely imaginary roots).
    J = first_order([[9 - 1, 0], [0, 9 - 1]], [[0, 6], [-6, 0]])
    blocks = jordan_blocks(J)
    assert sorted((sp.im(e), size) for e, size in blocks) == [(-4, 1), (-2, 1), (2, 1), (4, 1)]
    (s,) = sets_of(ROTATING.format(W=3))
    assert (s["verdict"], s["proof"], s["main_result"]) == (S, LINEAR, I_)
    assert sorted(round(r["im"], 12) for r in s["roots"]) == [-4, -2, 2, 4]
    assert all(r["re"] == 0 and r["multiplicity"] == 1 for r in s["roots"])


def test_oscillator_turning_at_its_own_frequency_has_a_semisimple_double_zero_root():
    # W = w0 = 1: lam = +-i(W +- w0) = 0, 0, +-2i. In the turning frame the inertial
    # z_in = a e^(i t) + b e^(-i t) is z = e^(-i t) z_in = a + b e^(-2 i t): bounded, so the
    # double zero root is semisimple (two eigenvectors: every point z = a at rest with
    # spring and centrifugal force in balance, k = m W^2, is an equilibrium). Stable; the
    # Main Result sees more zero roots than 2m = 0 and is undecided.
    J = first_order([[0, 0], [0, 0]], [[0, 2], [-2, 0]])
    assert sorted((str(e), size) for e, size in jordan_blocks(J)) == [
        ("-2*I", 1), ("0", 1), ("0", 1), ("2*I", 1)]
    (s,) = sets_of(ROTATING.format(W=1))
    assert s["kind"] == "continuum" and s["dimension"] == 2  # the whole plane
    assert (s["verdict"], s["proof"]) == (S, LINEAR)
    assert linear_result(s)["drift_only"] is False


FREE = """
cdyn: 1
name: free_particle
coordinates: [x]
forces: ["0"]
initial: {q: {x: 0}, q_dot: {x: 0}}
simulate: {t_end: 1}
"""


def test_free_particle_drifts_along_its_line_of_equilibria():
    # q_ddot = 0: every x is an equilibrium (a line); J = [[0, 1], [0, 0]] is one Jordan
    # block of the double zero root: x = x0 + v t leaves every neighbourhood of x0. The
    # paper calls such a drift along a continuum unstable (Example 11's z-axis, z = r t +
    # c: "every equilibrium position on the z-axis is conditionally unstable"), and a
    # verdict is about the points of the set: conditionally unstable, by drift alone.
    assert jordan_blocks(first_order([[0]], [[0]])) == [(0, 2)]
    (s,) = sets_of(FREE)
    assert (s["verdict"], s["proof"], s["main_result"]) == (U, LINEAR, I_)
    result = linear_result(s)
    assert result["drift_only"] is True and "drift" in result["detail"]
    assert s["roots"] == [{"re": 0.0, "im": 0.0, "multiplicity": 2}]


OSCILLATOR = """
cdyn: 1
name: oscillator
coordinates: [x]
parameters: {{k: {k}, c: {c}}}
forces: ["-k*x - c*x_dot"]
initial: {{q: {{x: 0.1}}, q_dot: {{x: 0}}}}
simulate: {{t_end: 1}}
"""


def test_damped_oscillator_keeps_the_main_result():
    # lam^2 + c lam + k, c = 1, k = 4: lam = (-1 +- i sqrt(15))/2, both Re < 0: the Main
    # Result decides (asymptotically stable) and keeps its proof; the exact test agrees
    J = first_order([[-4]], [[-1]])
    assert all(sp.re(e) == sp.Rational(-1, 2) for e, _ in jordan_blocks(J))
    (s,) = sets_of(OSCILLATOR.format(k=4, c=1))
    assert (s["verdict"], s["proof"]) == (A, LIN)
    assert s["proofs"][:2] == [LIN, LINEAR]


def test_undamped_oscillator_is_stable():
    # lam^2 + 4: +-2i, simple, hence semisimple: stable (not asymptotically)
    assert sorted(str(e) for e, size in jordan_blocks(first_order([[-4]], [[0]]))
                  if size == 1) == ["-2*I", "2*I"]
    (s,) = sets_of(OSCILLATOR.format(k=4, c=0))
    assert (s["verdict"], s["proof"], s["main_result"]) == (S, LINEAR, I_)


def test_positive_real_root_is_unstable():
    # k = -1: lam^2 - 1, lam = +-1: the Main Result decides (unstable); the exact test
    # agrees and is listed beside it
    assert sorted(e for e, _ in jordan_blocks(first_order([[1]], [[0]]))) == [-1, 1]
    (s,) = sets_of(OSCILLATOR.format(k=-1, c=0))
    assert (s["verdict"], s["proof"]) == (U, LIN) and LINEAR in s["proofs"]


RESONANT = """
cdyn: 1
name: resonant
coordinates: [x, y]
forces: ["-x", "-y + x"]
initial: {q: {x: 0.1, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 1}
"""


def test_defective_imaginary_root_is_unstable():
    # x'' = -x, y'' = -y + x: y is driven at its own frequency, y = -(t/2) cos t + ...
    # grows (secular term): +-i are double roots with one eigenvector each (Jordan blocks
    # of size 2). The Main Result sees (lam^2 + 1)^2 on the axis and is undecided.
    assert sorted((str(e), size) for e, size in jordan_blocks(
        first_order([[-1, 0], [1, -1]], [[0, 0], [0, 0]]))) == [("-I", 2), ("I", 2)]
    (s,) = sets_of(RESONANT)
    assert (s["verdict"], s["proof"], s["main_result"]) == (U, LINEAR, I_)
    assert linear_result(s)["drift_only"] is False
    assert sorted((r["im"], r["multiplicity"]) for r in s["roots"]) == [(-1, 2), (1, 2)]
    assert "1i (x2)" in format_table({"spec": "r", "n": 2, "h": 0, "u": 0, "m": 0,
                                      "sets": [{**s, "_shape": "point"}]}, [])


SLIDER = """
cdyn: 1
name: slider
coordinates: [x, y]
forces: ["-x", "-y"]
constraints:
  nonholonomic:
    - "y_dot - x_dot"
initial: {q: {x: 0.1, y: 0}, q_dot: {x: 0}}
simulate: {t_end: 1}
"""


def test_linear_nonholonomic_constraint_line_of_equilibria_is_stable():
    # psi = y_dot - x_dot (constant coefficients): the allowed velocity is (1, 1) s_dot,
    # and with the ideal constraint force along (-1, 1), s = (x + y)/2 obeys s'' = -s,
    # while d = y - x is constant. Equilibria: x + y = 0 (a line). On the constraint
    # manifold (dx, dy, v) with dx_dot = dy_dot = v: roots +-i (s) and 0 (d), all simple:
    # stable, not asymptotically. The Main Result (2(n - m) = 2 roots, on the axis) is
    # undecided.
    # First-order matrix on the manifold, coordinates (s, d, v): s' = v, d' = 0, v' = -s
    K = sp.Matrix([[0, 0, 1], [0, 0, 0], [-1, 0, 0]])
    assert all(size == 1 for _, size in jordan_blocks(K))
    (s,) = sets_of(SLIDER)
    assert s["kind"] == "continuum"
    assert (s["verdict"], s["proof"], s["main_result"]) == (S, LINEAR, I_)


BALL = """
cdyn: 1
name: ball_on_turntable
coordinates: [x, y, thx, thy, thz]
parameters: {m: 1, a: 1, Om: 1.4}
mass: [m, m, 2*m*a**2/5, 2*m*a**2/5, 2*m*a**2/5]
forces: ["0", "0", "0", "0", "0"]
constraints:
  nonholonomic:
    - "x_dot - a*thy_dot + Om*y"
    - "y_dot + a*thx_dot - Om*x"
initial:
  q: {x: 0.1, y: 0, thx: 0, thy: 0, thz: 0}
  q_dot: {thx: 0, thy: 0, thz: 0}
simulate: {t_end: 1}
"""


def test_ball_at_the_centre_of_a_turntable():
    # A ball (radius a, I = 2 m a^2 / 5) rolling on a table turning at Om; the angles'
    # rates are the angular velocity (th_dot = omega: a sphere's Euler equations are
    # linear). No slip: v = Om z x r + a omega x z. Newton m v' = F, I omega' = (-a z) x F
    # give v' = Om z x v - (m a^2 / I) v', so v' = (2 Om / 7) z x v: the centre circles at
    # 2 Om / 7 = 0.4, roots +-0.4i. The angles integrate omega: thz = omega_z t, and
    # thx, thy grow at the rate Om times the circle's centre offset / a: a drift along the
    # set of equilibria (x = y = 0, every angle), while x, y stay bounded. So each point
    # (in these coordinates) is unstable by drift alone; the position is stable.
    Om = sp.Rational(7, 5)
    # (vx, vy) part: v' = (2 Om / 7) [[0, -1], [1, 0]] v: eigenvalues +-0.4 i
    assert sorted(sp.im(e) for e in (2 * Om / 7 * sp.Matrix([[0, -1], [1, 0]])).eigenvals()
                  ) == [sp.Rational(-2, 5), sp.Rational(2, 5)]
    (s,) = sets_of(BALL)
    assert (s["verdict"], s["proof"]) == (U, LINEAR)
    result = linear_result(s)
    assert result["drift_only"] is True
    assert "in thx, thy, thz" in result["detail"] and "x, y stay near" in result["detail"]
    nonzero = sorted((r["im"], r["multiplicity"]) for r in s["roots"] if r["im"])
    assert [(round(im, 12), k) for im, k in nonzero] == [(-0.4, 1), (0.4, 1)]


NONLINEAR = """
cdyn: 1
name: cubic_spring
coordinates: [x]
forces: ["-x - x**3"]
initial: {q: {x: 0.1}, q_dot: {x: 0}}
simulate: {t_end: 1}
"""


def test_a_nonlinear_critical_case_stays_inconclusive_and_says_why():
    # x'' = -x - x^3: roots +-i (critical), Q of degree 3: not a linear system, so the
    # roots on the axis decide nothing (no potential is given: no energy theorem either)
    (s,) = sets_of(NONLINEAR)
    assert (s["verdict"], s["proof"]) == (I_, None)
    assert "not applicable" in s["reason"] and "degree 3" in s["reason"]
    assert "1i" in s["reason"] and "-1i" in s["reason"]


VALLEY = """
cdyn: 1
name: valley
coordinates: [x, y]
mass: [1, 1]
potential: "(x - y)**2/2"
initial: {q: {x: 0.1, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 1}
"""


def test_drift_along_a_set_that_morse_bott_proves_stable_is_no_conflict():
    # V = (x - y)^2 / 2: d = x - y obeys d'' = -2 d (roots +-i sqrt 2), s = (x + y)/2
    # obeys s'' = 0 (a double zero root, one Jordan block): every point of the line
    # x = y drifts along it (unstable points), while the set is a Morse-Bott minimum of
    # V (transverse curvature 2): the set is stable. Both hold; the verdict is the points'
    # (the exact linear test decides first), Morse-Bott's set statement stands beside it.
    J = first_order([[-1, 1], [1, -1]], [[0, 0], [0, 0]])
    assert sorted((str(e), size) for e, size in jordan_blocks(J)) == sorted(
        [("0", 2), ("sqrt(2)*I", 1), ("-sqrt(2)*I", 1)])
    (s,) = sets_of(VALLEY)
    assert (s["verdict"], s["proof"]) == (U, LINEAR)
    assert linear_result(s)["drift_only"] is True
    morse = next(t for t in s["theorems"] if t["theorem"] == "Morse-Bott set stability")
    assert morse["hypotheses_met"] and morse["conclusion"] == "stable"
    assert "CONFLICT" not in s["reason"]
