"""The roots of Eq. (125) as shown: exact multiplicities and exactly zero parts where the
coefficients are rational, clustered and cleaned below the accuracy of the 50-digit roots
where they are not."""

from __future__ import annotations

import textwrap

import mpmath
import sympy as sp

from cdyn.engine.analysis.classify import analyze, format_table
from cdyn.engine.analysis.roots import clustered, format_root
from cdyn.engine.spec.document import load_spec_text

DOUBLE = """
cdyn: 1
name: double_root
coordinates: [x]
parameters: {a: 3.30151}
forces: ["2*a*x_dot - a**2*x"]
initial: {q: {x: 0.1}, q_dot: {x: 0}}
simulate: {t_end: 1}
"""


def test_a_real_double_root_is_one_root_of_multiplicity_two():
    # x'' = 2 a x' - a^2 x: lam^2 - 2 a lam + a^2 = (lam - a)^2, a = 3.30151 (exactly
    # 330151/100000 in the spec): one real root of multiplicity 2. In double precision its
    # two computed copies split by ~sqrt(eps) a = 5e-8 into a complex pair, which the
    # table used to show as 3.30151-6.2571e-08i.
    doc, notes = analyze(load_spec_text(textwrap.dedent(DOUBLE)))
    (s,) = doc["sets"]
    assert s["roots"] == [{"re": 3.30151, "im": 0.0, "multiplicity": 2}]
    table = format_table(doc, notes)
    assert "roots: 3.30151 (x2)" in table
    assert "positive real part (3.30151 (x2))" in s["reason"]
    assert "e-08i" not in table


def test_inexact_roots_are_clustered_below_their_accuracy():
    # (lam - 2)^3 (lam^2 + 1) with its constant term off by a relative 1e-36 (an inexact
    # coefficient): the triple root splits by ~(1e-36 * 8 / 5)^(1/3) ~ 1e-12 into three
    # roots (below the cluster radius 1e-10), +-i move by ~1e-36 (below the 1e-30 that
    # 50-digit roots of such coefficients resolve); shown as one root 2 of multiplicity 3,
    # and +-i with the real part cleaned to 0
    lam = sp.Symbol("lam")
    coeffs = sp.Poly(sp.expand((lam - 2) ** 3 * (lam**2 + 1)), lam).all_coeffs()
    with mpmath.workdps(50):
        mp = [mpmath.mpf(int(c)) for c in coeffs]
        mp[-1] *= 1 + mpmath.mpf(10) ** -36
        roots = [complex(r) for r in mpmath.polyroots(mp, maxsteps=400, extraprec=200)]
    assert len({r.real for r in roots}) > 2  # the copies differ
    groups = clustered(roots)
    shown = sorted(format_root(r, k) for r, k in groups)
    assert shown == ["-1i", "1i", "2 (x3)"]
