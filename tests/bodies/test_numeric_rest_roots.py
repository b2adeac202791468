"""A rigid body's rest orientations found only numerically get the verdicts their roots
imply: the double zero root of the quaternion's unit norm, blurred by the located point's
error to |lam| ~ 1e-21 (or 1e-9 for a coarser point), is a zero root, so the lowest rest
orientation of a hanging body is stable (Lagrange-Dirichlet: a strict minimum of V on the
constraint manifold, modulo p -> -p) without a "conditionally unstable" from the
linearisation and a CONFLICT line; a rest orientation with a genuinely positive root
keeps its "conditionally unstable".

The expected roots are derived here in rotation vectors (no quaternions): at a rest
orientation R*, R = R* (I + [theta] + [theta]^2 / 2) to second order, V's Hessian H in
theta is diagonal for these orientations, and with the inertia about the fixed point
diag(I1, I2, I3) (no gyroscopic terms at rest) the roots are lam^2 = -H_ii / I_i.
"""

import pytest
import sympy as sp

import cdyn
from cdyn.engine.analysis.classify import analyze
from cdyn.engine.analysis.verdicts import STABLE, UNSTABLE

M, G, L, K = 1, sp.Rational(981, 100), sp.Rational(1, 2), 1
INERTIA = (1, 2, 3)

# The centre of mass l below the fixed point, written as its potential -m g l R33 (the
# inertia is about the fixed point), and a torsion spring k (1 - R11) that makes the
# lowest orientation an isolated minimum (gravity alone leaves the turn about the vertical
# free). symbolic_timeout 0.01: the symbolic solve gives up, the numeric search finds all.
SPEC = """\
cdyn: 1
name: hang
parameters: {m: 1, g: 9.81, l: 0.5, k: 1}
bodies:
  b:
    mass: m
    inertia: [1, 2, 3]
    position: fixed
potential: -m*g*l*b_R33 + k*(1 - b_R11)
equilibria:
  symbolic_timeout: 0.01
  starts: 40
  bounds: {b_p0: [-1.5, 1.5], b_p1: [-1.5, 1.5], b_p2: [-1.5, 1.5], b_p3: [-1.5, 1.5]}
"""


def _expected_roots(R_star: sp.Matrix) -> list[complex]:
    """The nonzero roots at the rest orientation R_star, from V's Hessian in theta."""
    th = sp.symbols("t1:4")
    hat = sp.Matrix([[0, -th[2], th[1]], [th[2], 0, -th[0]], [-th[1], th[0], 0]])
    R = R_star * (sp.eye(3) + hat + hat * hat / 2)
    V = -M * G * L * R[2, 2] + K * (1 - R[0, 0])
    H = sp.hessian(V, th).subs({t: 0 for t in th})
    assert H == sp.diag(*H.diagonal())  # principal axes: the roots decouple
    roots = []
    for h, inertia in zip(H.diagonal(), INERTIA, strict=True):
        w = complex(sp.sqrt(-sp.Rational(h) / inertia))
        roots += [w, -w]
    return sorted(roots, key=lambda z: (round(z.real, 9), round(z.imag, 9)))


def _set_near(doc: dict, coordinate: str) -> dict:
    """The set whose point has |coordinate| = 1 (the other quaternion parts 0)."""
    return next(s for s in doc["sets"]
                if s["point"] is not None and abs(abs(s["point"][coordinate]) - 1) < 1e-9)


def _nonzero(entry: dict) -> list[complex]:
    roots = [complex(r["re"], r["im"]) for r in entry["roots"]
             for _ in range(r["multiplicity"]) if complex(r["re"], r["im"]) != 0]
    return sorted(roots, key=lambda z: (round(z.real, 9), round(z.imag, 9)))


@pytest.mark.slow  # ~90 s with a cold model cache (the body's symbolic model), ~5 s warm
def test_hanging_body_numeric_rest_orientations(tmp_path):
    path = tmp_path / "hang.yaml"
    path.write_text(SPEC)
    doc, _ = analyze(cdyn.load(path))

    lowest = _set_near(doc, "b_p0")  # p = +-(1, 0, 0, 0): R = I
    expected = _expected_roots(sp.eye(3))
    assert all(z.real == 0 for z in expected)  # a strict minimum: all frequencies real
    assert lowest["zero_roots"] == 2  # 2m, the unit-norm direction only
    assert _nonzero(lowest) == pytest.approx(expected, abs=1e-9)
    assert lowest["verdict"] == STABLE and lowest["main_result"] != UNSTABLE
    assert "CONFLICT" not in lowest["reason"]

    # p = +-(0, 0, 0, 1), the turn by pi about the vertical: gravity at its minimum, the
    # spring at its maximum; the root sqrt(k / I3) is genuine and far above any bound.
    turned = _set_near(doc, "b_p3")
    expected = _expected_roots(sp.diag(-1, -1, 1))
    assert max(z.real for z in expected) == pytest.approx((K / INERTIA[2]) ** 0.5)
    assert turned["zero_roots"] == 2
    assert _nonzero(turned) == pytest.approx(expected, abs=1e-9)
    assert turned["verdict"] == UNSTABLE and turned["main_result"] == UNSTABLE
    assert "CONFLICT" not in turned["reason"]
