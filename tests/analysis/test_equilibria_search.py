"""The search for equilibria: the all-starts-at-once numeric search, the split of the
equations by their factors, and Example 3 (even p), whose symbolic solve of the whole
system never finished.

Expectations are closed forms: the roots of x**2 - 2 and of x**7; for Example 3 the
equilibria of V = (x1**2 - x2**2)/2 on phi = x1**8/8 + x1 - x2**6/6 - x2**10/10 = 0, where
grad V is parallel to grad phi: x2 * F = 0 with F = x1**7 + 1 - x1*(x2**4 + x2**8)
(derived by hand), so x2 = 0 (x1 = 0 or x1**7 = -8) or F = phi = 0; and each point's
stability from the sign of the second derivative of the Lagrangian V - mu*phi along the
constraint's tangent (a strict minimum of V on the curve is stable, a maximum unstable).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import sympy as sp

from cdyn.engine.analysis import factor_split, multistart
from cdyn.engine.api.equilibria import equilibria
from tests.helpers import PAPER_SPECS

x1, x2 = sp.symbols("x1 x2")


def test_all_starts_find_both_roots_of_a_quadratic_and_a_multiple_root():
    F = multistart.batch_residual([x1**2 - 2, x2**7], [x1, x2])
    rng = np.random.default_rng(1)
    X0 = rng.uniform(-10, 10, size=(50, 2))
    ends = multistart.least_squares_all(F, X0, np.full(2, -10.0), np.full(2, 10.0))
    assert np.allclose(np.abs(ends[:, 0]), np.sqrt(2), rtol=0, atol=1e-12)
    assert {round(x, 9) for x in ends[:, 0]} == {round(np.sqrt(2), 9), -round(np.sqrt(2), 9)}
    # x2**7: Gauss-Newton converges only linearly (by 6/7 a step), yet within the budget
    # to where the residual is below the acceptance tolerance of 1e-9
    assert np.all(np.abs(ends[:, 1]) ** 7 < 1e-9)


def test_the_search_keeps_inside_its_box():
    F = multistart.batch_residual([x1 - 5], [x1])
    ends = multistart.least_squares_all(F, np.array([[0.0], [1.0]]), np.array([-2.0]),
                                        np.array([2.0]))
    assert np.all(ends <= 2.0)  # the root x1 = 5 lies outside: the starts stop at the wall


def test_difference_jacobian_matches_the_derivative():
    F = multistart.batch_residual([x1**3 * x2, sp.sin(x2)], [x1, x2])
    X = np.array([[0.7, -1.3], [2.0, 0.5]])
    J = multistart.jacobian_fd(F, X)
    exact = np.array([[[3 * a**2 * b, a**3], [0.0, np.cos(b)]] for a, b in X])
    assert np.allclose(J, exact, rtol=1e-8, atol=1e-10)


def test_factor_split_of_example_3_even():
    F = x1**7 - x1 * x2**8 - x1 * x2**4 + 1
    G = x1**6 - x1**5 + x1**4 - x1**3 + x1**2 - x1 + 1
    phi = 15 * x1**8 + 120 * x1 - 12 * x2**10 - 20 * x2**6
    eqs = [x2**6 * (x2**4 + 1) * F, x2 * (x1 + 1) * F * G, phi]
    systems = factor_split.split_systems(eqs, [x1, x2])
    # x2**4 + 1 > 0 is no branch; x2 (or F) from the first equation satisfies the second
    as_sets = sorted(sorted(map(str, s)) for s in systems)
    assert as_sets == sorted([sorted(map(str, [x2, phi])), sorted(map(str, [F, phi]))])
    assert factor_split.bezout_bound([F, phi], [x1, x2]) == 9 * 10
    assert factor_split.hopeless([F, phi], [x1, x2])
    assert not factor_split.hopeless([x2, phi], [x1, x2])
    todo, note = factor_split.plan(eqs, [x1, x2])
    assert [sorted(map(str, s)) for s in todo] == [sorted(map(str, [x2, phi]))]
    assert "Bezout number 90" in note


def test_no_split_when_every_subsystem_is_small():
    eqs = [x1 * (x1 - 1), x2**2 - 4]
    assert factor_split.plan(eqs, [x1, x2]) == ([eqs], "")
    assert factor_split.split_systems([sp.sin(x1)], [x1]) is None  # not polynomial


def _constrained_second_derivative(a: float, b: float) -> float:
    """d2/ds2 of V - mu*phi along the tangent of phi = 0 at (a, b) (hand-derived)."""
    phi_1, phi_2 = a**7 + 1, -(b**5 + b**9)
    mu = a / phi_1  # grad V = mu grad phi: V_x1 = x1
    H = np.diag([1.0 - mu * 7 * a**6, -1.0 + mu * (5 * b**4 + 9 * b**8)])
    t = np.array([-phi_2, phi_1])
    return float(t @ H @ t)


@pytest.mark.slow
def test_example_3_even_finishes_and_every_equilibrium_is_right():
    started = time.perf_counter()
    found = equilibria(PAPER_SPECS / "ex03_power_constraint_even.yaml")
    assert time.perf_counter() - started < 120  # the whole-system solve alone ran past it
    points = [(s.point["x1"], s.point["x2"], s.verdict, s.entry["kind"]) for s in found.sets]
    assert all(kind == "isolated" for *_, kind in points)
    on_axis = sorted(a for a, b, *_ in points if abs(b) < 1e-12)
    assert on_axis == pytest.approx(sorted([0.0, -(8.0 ** (1 / 7))]), abs=1e-12)
    off_axis = [(a, b) for a, b, *_ in points if abs(b) >= 1e-12]
    assert len(off_axis) == 4  # F = phi = 0: (-1.566, +-1.347), (0.378, +-1.047)
    for a, b in off_axis:
        assert abs(a**7 + 1 - a * (b**4 + b**8)) < 1e-8
        assert abs(a**8 / 8 + a - b**6 / 6 - b**10 / 10) < 1e-8
    for a, b, verdict, _ in points:
        curvature = _constrained_second_derivative(a, b)
        expected = "conditionally stable" if curvature > 0 else "conditionally unstable"
        assert verdict == expected, (a, b, curvature)
    assert any("Bezout number 90" in n for n in found.notes)
