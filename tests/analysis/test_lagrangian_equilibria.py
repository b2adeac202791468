"""`cdyn equilibria` on a kinetic_energy spec: the bead on a hoop spinning at w, written in
the rotating frame (T = T2 + T0, no explicit t) with light Rayleigh damping.

The reference is derived here by hand. With f(th) = m R^2 w^2 sin th cos th - m g R sin th
the equation is m R^2 th'' + c R^2 th' = f(th): equilibria sin th (w^2 cos th - g/R) = 0,
i.e. th = 0, th = pi and, for w^2 > g/R only, cos th = g/(R w^2) (the pitchfork at
w^2 = g/R). Linearised: m R^2 s^2 + c R^2 s - f'(th*) = 0 with
f'(th) = m R^2 w^2 cos 2th - m g R cos th; both roots in the left half-plane (c > 0) when
f'(th*) < 0, a positive root when f'(th*) > 0.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.analysis.classify import analyze
from cdyn.engine.analysis.verdicts import ASYMPTOTIC, UNSTABLE
from cdyn.engine.spec.document import load_spec
from tests.helpers import ROOT

HOOP = ROOT / "specs" / "lagrangian" / "bead_on_spinning_hoop.yaml"
M_, R_, G_, C_ = 1.0, 1.0, 9.81, 0.05
#: The critical spin rate sqrt(g/R).
W_CRIT = math.sqrt(G_ / R_)


def expected_equilibria(w: float) -> dict[float, tuple[str, np.ndarray]]:
    """Angle in (-pi, pi] -> (verdict, roots of the characteristic equation), by hand."""
    angles = [0.0, math.pi]
    if w**2 > G_ / R_:
        side = math.acos(G_ / (R_ * w**2))
        angles += [side, -side]
    out = {}
    for th in angles:
        f_prime = M_ * R_**2 * w**2 * math.cos(2 * th) - M_ * G_ * R_ * math.cos(th)
        roots = np.roots([M_ * R_**2, C_ * R_**2, -f_prime])
        out[th] = (UNSTABLE if roots.real.max() > 0 else ASYMPTOTIC, roots)
    return out


def wrapped(th: float) -> float:
    """th in (-pi, pi]."""
    return math.pi - (math.pi - th) % (2 * math.pi)


def found_equilibria(w: float) -> dict[float, dict]:
    """Angle in (-pi, pi] -> the document entry, one per distinct angle."""
    doc, _ = analyze(load_spec(HOOP, {"w": repr(w)}))
    out: dict[float, dict] = {}
    for s in doc["sets"]:
        assert s["kind"] == "isolated"
        th = wrapped(float(s["point"]["th"]))
        key = next((k for k in out if abs(wrapped(k - th)) < 1e-8), th)
        out.setdefault(key, s)
    return out


def lam_roots(polynomial: str) -> np.ndarray:
    lam = sp.Symbol("lam")
    poly = sp.Poly(sp.sympify(polynomial, locals={"lam": lam}), lam)  # cdyn's own output
    return np.roots([float(c) for c in poly.all_coeffs()])


@pytest.mark.parametrize("w", [2.0, 1.02 * W_CRIT, 4.0])
def test_hoop_pitchfork_equilibria_and_verdicts(w):
    expected = expected_equilibria(w)
    found = found_equilibria(w)
    assert len(found) == len(expected), (w, sorted(found))
    for th, (verdict, roots) in expected.items():
        key = min(found, key=lambda k, th=th: abs(wrapped(k - th)))
        assert abs(wrapped(key - th)) < 1e-8, (w, th, sorted(found))
        entry = found[key]
        assert entry["verdict"] == verdict, (w, th, entry["reason"])
        np.testing.assert_allclose(np.sort_complex(lam_roots(entry["characteristic_polynomial"])),
                                   np.sort_complex(roots), rtol=1e-9, atol=1e-9)


def test_bottom_loses_stability_at_the_critical_speed():
    below = found_equilibria(0.98 * W_CRIT)
    above = found_equilibria(1.02 * W_CRIT)
    bottom = [below[k] for k in below if abs(k) < 1e-8][0]
    assert bottom["verdict"] == ASYMPTOTIC
    assert [above[k] for k in above if abs(k) < 1e-8][0]["verdict"] == UNSTABLE
    sides = sorted(k for k in above if 1e-8 < abs(k) < math.pi - 1e-8)
    side = math.acos(1 / 1.02**2)
    np.testing.assert_allclose(sides, [-side, side], atol=1e-8)
    assert len(below) == 2  # only the bottom and the top below the critical speed


def test_cli_equilibria_shows_both_sides_of_the_bifurcation():
    runner = CliRunner()
    counts = {}
    for w in ("2", "4"):
        result = runner.invoke(app, ["equilibria", str(HOOP), "--set", f"w={w}", "--json"])
        assert result.exit_code == 0, result.output
        doc = json.loads(result.stdout)
        counts[w] = len({round(wrapped(float(s["point"]["th"])), 6) for s in doc["sets"]})
    assert counts == {"2": 2, "4": 4}
