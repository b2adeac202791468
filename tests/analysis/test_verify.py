"""`cdyn equilibria --verify`: evidence by simulation beside the verdicts.

The expectations come from the mechanics, not from the code under test: the bead on
y = x^4 - a x^2 has minima of V = m g y at x = +-sqrt(a/2) (a center without damping, an
attractor with c > 0) and a maximum at x = 0 (V'' < 0: leaves exponentially at rate
sqrt(-V''_eff/m_eff) computed here with sympy); on Example 11's z-axis every point is an
equilibrium and z_dot is unconstrained there (psi = x_dot - y z_dot at y = 0), so a
velocity along the axis gives z = r t + c: a distance that grows like t^1.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from cdyn.engine.analysis import evidence as ev
from cdyn.engine.api.equilibria import equilibria
from tests.helpers import ROOT as REPO

BEAD = REPO / "specs" / "stability" / "bead_quartic_wire.yaml"
EX11 = REPO / "specs" / "paper" / "ex11_nonholonomic.yaml"
STABLE_WORDS = ("stays near", "approaches")


def _by_x(found) -> dict:
    """The bead's sets by their x coordinate (rounded)."""
    return {round(s.point["x"], 6): s.entry for s in found.sets}


def test_growth_laws_from_closed_forms():
    t = np.linspace(0.0, 10.0, 400)
    grows = ev.classify_growth(t, 1e-3 * np.exp(1.3 * t))
    assert grows.word == ev.LEAVES and grows.growth == ev.EXPONENTIAL
    assert grows.rate == pytest.approx(1.3, rel=1e-6)
    drifts = ev.classify_growth(t, np.hypot(1e-3, 1e-3 * t))
    assert drifts.word == ev.LEAVES and drifts.growth == ev.POLYNOMIAL
    # the offset c of z = r t + c bends log d against log t near the onset: slope 0.94 here
    assert drifts.rate == pytest.approx(1.0, abs=0.1)
    center = ev.classify_growth(t, 1e-3 * (1.5 + 0.5 * np.cos(6 * t)) / 2.0)
    assert center.word == ev.STAYS_NEAR and center.max_ratio == pytest.approx(1.0)
    decays = ev.classify_growth(t, 1e-3 * np.exp(-t))
    assert decays.word == ev.APPROACHES
    assert decays.final_ratio == pytest.approx(np.exp(-10.0))
    blown = ev.classify_growth(t, np.where(t < 5, np.exp(3 * t), np.nan))
    assert blown.word == ev.LEAVES  # a blow-up (NaN) ends the series, it does not hide it
    assert ev.combine([ev.STAYS_NEAR, ev.LEAVES, ev.APPROACHES]) == ev.LEAVES
    assert ev.combine([ev.NO_EVIDENCE]) == ev.NO_EVIDENCE


def test_bead_undamped_minima_stay_near_and_the_top_leaves_exponentially():
    found = equilibria(BEAD, verify=True)
    sets = _by_x(found)
    a, g = 1.0, 9.81
    x_min = float(np.sqrt(a / 2))
    for x in (x_min, -x_min):
        e = sets[round(x, 6)]["evidence"]
        assert e["word"] == "stays near"
        # a center: no root off the axis, so the horizon is the spec's t_end - t_start
        (point,) = e["points"]
        assert point["horizon"] == pytest.approx(10.0)
        assert "critical case" in point["horizon_source"]
    top = sets[0.0]["evidence"]
    assert top["word"] == "leaves"
    assert top["points"][0]["growth"] == "exponential"
    # The linearisation at x = 0 on the wire (y ~ -a x^2): m (1 + 0) x'' = 2 m g a x,
    # so s = sqrt(2 g a); the horizon is 10 / s.
    s = float(sp.sqrt(2 * g * a))
    assert top["points"][0]["horizon"] == pytest.approx(10.0 / s, rel=1e-6)
    exponential = [r for r in top["points"][0]["runs"]
                   if r["growth"] == "exponential" and r["size"] == 1e-3]
    assert exponential and all(r["rate"] == pytest.approx(s, rel=0.25) for r in exponential)


def test_bead_damped_minima_approach():
    found = equilibria(BEAD, {"c": "0.3"}, verify=True)
    sets = _by_x(found)
    x_min = round(float(np.sqrt(0.5)), 6)
    for x in (x_min, -x_min):
        assert sets[x]["verdict"] == "conditionally asymptotically stable"
        assert sets[x]["evidence"]["word"] == "approaches"
        # damped: the horizon is 10 slowest time scales 1/|Re lam|, Re lam = -c / (2 m_eff)
        # with m_eff = m (1 + y'(x)^2) = m at the minimum (y' = 0 there)
        (point,) = sets[x]["evidence"]["points"]
        assert point["horizon"] == pytest.approx(10.0 / (0.3 / 2), rel=1e-6)
    assert sets[0.0]["evidence"]["word"] == "leaves"


def test_ring_of_equilibria_drifts_along_but_stays_near_the_set():
    """Example 8B: a ring of equilibria, stable as a set (Morse-Bott); a velocity along
    the ring moves the bead around it: it leaves the base point, not the ring."""
    found = equilibria(REPO / "specs" / "paper" / "ex08b_paraboloid_ring.yaml", verify=True)
    (ring,) = [s for s in found.sets if s.kind == "continuum"]
    runs = [r for p in ring.entry["evidence"]["points"] for r in p["runs"]]
    along = [r for r in runs if r["direction"] == "along the set"]
    assert along and all(r["word"] == "leaves" for r in along)
    assert all(r["set_word"] == "stays near" for r in runs)
    assert ring.entry["evidence"]["set_word"] == "stays near"


def test_ex11_z_axis_leaves_polynomially():
    found = equilibria(EX11, verify=True)
    (axis,) = [s for s in found.sets if s.zero_roots == 6]
    e = axis.entry["evidence"]
    assert axis.verdict == "inconclusive" and e["word"] == "leaves"
    along = [r for p in e["points"] for r in p["runs"] if r["direction"] == "along the set"]
    assert along and all(r["word"] == "leaves" and r["growth"] == "polynomial"
                         for r in along)
    # z = r t + c: the distance grows like t^1
    assert all(r["rate"] == pytest.approx(1.0, abs=0.15) for r in along)
    assert "critical case" in e["points"][0]["horizon_source"]


def test_without_verify_no_evidence_key_and_the_horizon_option(tmp_path):
    assert all("evidence" not in s for s in equilibria(BEAD).document["sets"])
    out = tmp_path / "eq.json"
    found = equilibria(BEAD, verify_horizon=2.5, output=out)
    doc = json.loads(out.read_text())
    for s in doc["sets"]:
        assert all(p["horizon"] == 2.5 and p["horizon_source"] == "--verify-horizon"
                   for p in s["evidence"]["points"])
    assert "evidence: " in found.table()


def _agrees(verdict: str, word: str) -> bool:
    if verdict == "conditionally unstable":
        return word == "leaves"
    if verdict in ("conditionally stable", "conditionally asymptotically stable"):
        return word in STABLE_WORDS
    return True


def _word(p: dict, proof: str) -> str:
    """The evidence a proof speaks to: Morse-Bott proves the stability of the set (motions
    stay near the set, free to drift along it), the other tests that of its points."""
    return p["set_word"] if proof == "Morse-Bott set stability" else p["word"]


def _check_agreement(found) -> None:
    """Every proven verdict (of a set, or of a stretch of a continuum) agrees with the
    evidence at its points."""
    for s in found.document["sets"]:
        e = s["evidence"]
        assert e["word"] != "no evidence", s
        for p in e["points"]:
            if p["region"] is not None:
                r = s["regions"][p["region"]]
                if r.get("proof"):
                    word = _word(p, r["proof"])
                    assert _agrees(r["verdict"], word), (r, word, p["where"])
            elif p["label"] != "boundary" and s["proof"] and not s["regions"]:
                word = _word(p, s["proof"])
                assert _agrees(s["verdict"], word), (s["verdict"], word)


@pytest.mark.parametrize("name", ["ex08b_paraboloid_ring", "ex09b_damped_linear",
                                  "ex10a_line_of_equilibria"])
def test_evidence_agrees_with_proven_verdicts(name):
    _check_agreement(equilibria(REPO / "specs" / "paper" / f"{name}.yaml", verify=True))


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted((REPO / "specs" / "paper").glob("ex*.yaml")),
                         ids=lambda p: p.stem)
def test_evidence_agrees_on_every_paper_example(path):
    from cdyn.engine.errors import SpecError

    try:
        found = equilibria(path, verify=True)
    except SpecError as exc:  # the time-dependent examples have no equilibria to verify
        assert "depends on t" in str(exc)
        return
    _check_agreement(found)


def test_a_horizon_far_beyond_the_specs_time_scale_is_refused_at_once():
    """`--verify-horizon 1e308` ran every perturbed run into its own budgets (minutes, no
    message). Above 20 x (simulate.t_end - t_start) = 200 for the bead it is bad input,
    exit 2 with one line, before any run."""
    from tests.helpers import cli

    result = cli("equilibria", str(BEAD), "--verify-horizon", "1e308")
    assert result.exit_code == 2
    assert "--verify-horizon" in result.output and "at most 200" in result.output
    assert "Traceback" not in result.output


def test_distance_to_a_set_all_samples_at_once():
    """First order distance |J^+ E|: exact for a line, |r^2 - 4| / (2 r) for the circle
    r = 2 (E = x^2 + y^2 - 4, |grad E| = 2 r)."""
    from cdyn.engine.analysis.equilibria import EquilibriumSet
    from cdyn.engine.analysis.verify import set_distance

    x, y, z = sp.symbols("x y z")
    line = EquilibriumSet("continuum", 1, [y], {x: 1, y: y, z: 2}, [x - 1, z - 2])
    q = np.array([[1.0, 5.0, 2.0], [1.3, -1.0, 1.6], [0.0, 0.0, 0.0]])
    assert np.allclose(set_distance(line, [x, y, z])(q), np.hypot(q[:, 0] - 1, q[:, 2] - 2),
                       rtol=1e-14, atol=1e-14)
    circle = EquilibriumSet("continuum", 1, [], {}, [x**2 + y**2 - 4])
    pts = np.array([[2.0, 0.0], [0.0, 3.0], [1.0, 1.0]])
    r = np.hypot(pts[:, 0], pts[:, 1])
    assert np.allclose(set_distance(circle, [x, y])(pts), np.abs(r**2 - 4) / (2 * r),
                       rtol=1e-14, atol=1e-14)


def test_stretches_follow_the_fastest_unstable_root():
    from cdyn.engine.analysis.verify import MAX_STRETCHES, MIN_STRETCHES, stretch_count

    assert stretch_count(10.0, [complex(0, 3), complex(-1, 0)]) == MIN_STRETCHES
    # growth e^(rate * span) <= LEAVES_RATIO = 10: span <= ln 10 / rate
    assert stretch_count(10.0, [complex(2.3, 0)]) == int(np.ceil(10 * 2.3 / np.log(10)))
    assert stretch_count(10.0, [complex(50, 0)]) == MAX_STRETCHES


def test_a_motion_that_has_left_is_not_followed_to_the_horizon():
    """The bead's top x = 0 grows a perturbation like e^(s t), s = sqrt(2 g a): leaving
    (ratio 10) takes ~ln(10 * 2)/s from a position perturbation (cosh), far less than the
    horizon 10/s, so the run stops early, in the stretch where the ratio passed 10."""
    found = equilibria(BEAD, verify=True)
    top = _by_x(found)[0.0]["evidence"]["points"][0]
    s = float(np.sqrt(2 * 9.81))
    (position,) = [r for r in top["runs"] if r["direction"] == "position"]
    assert position["word"] == "leaves" and position["status"] == "ok"
    assert position["t_reached"] < 0.75 * top["horizon"]
    assert position["t_reached"] > np.log(10) / s  # not before it had left
