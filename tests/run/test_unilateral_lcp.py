"""Gauss's principle with inequalities (integrate.lcp) against an independent solution:
the minimiser of a strictly convex QP is unique, so enumerating every set of inequality
rows held as equalities (a KKT solve each) and keeping the one that is feasible with
non-negative multipliers gives the answer to compare with; with redundant rows the
multipliers are not unique, so theirs are checked by the KKT conditions instead.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from cdyn.engine.integrate.lcp import InfeasibleContact, gauss_with_inequalities

TOL = 1e-10


def _enumerate(M, x0, A, b, H, h):
    """The minimiser by enumeration of the active sets (KKT solve of each)."""
    n, m, k = len(x0), A.shape[0], H.shape[0]
    best = None
    for size in range(k + 1):
        for S in itertools.combinations(range(k), size):
            E = np.vstack([A, H[list(S)]])
            r = np.concatenate([b, h[list(S)]])
            K = np.block([[M, -E.T], [E, np.zeros((len(r), len(r)))]])
            try:
                sol = np.linalg.lstsq(K, np.concatenate([M @ x0, r]), rcond=None)[0]
            except np.linalg.LinAlgError:
                continue
            x, lam = sol[:n], sol[n + m:]
            if np.all(H @ x - h >= -TOL) and np.all(lam >= -TOL) and \
                    np.allclose(E @ x, r, atol=TOL):
                value = 0.5 * (x - x0) @ M @ (x - x0)
                if best is None or value < best[0] - TOL:
                    best = (value, x)
    return best[1]


def _check_kkt(M, x0, A, b, H, h, sol):
    n = len(x0)
    assert np.all(sol.lam >= 0)
    assert np.all(sol.slack >= -TOL)
    assert np.max(np.abs(sol.lam * sol.slack)) < TOL  # complementary
    if A.size:
        assert np.allclose(A @ sol.x, b, atol=TOL)
    # M (x - x0) - H^T lam lies in the row space of A (the equality multipliers)
    residual = M @ (sol.x - x0) - H.T @ sol.lam
    if A.size:
        mu = np.linalg.lstsq(A.T, residual, rcond=None)[0]
        residual = residual - A.T @ mu
    assert np.max(np.abs(residual)) < 1e-9 * max(1.0, np.abs(M @ x0).max())
    assert sol.x.shape == (n,)


@pytest.mark.parametrize("seed", range(12))
def test_random_problems_match_the_enumeration_of_active_sets(seed):
    rng = np.random.default_rng(seed)
    n, m, k = 4, seed % 2, 3
    R = rng.normal(size=(n, n))
    M = R @ R.T + n * np.eye(n)
    x0 = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m)
    H = rng.normal(size=(k, n))
    h = rng.normal(size=k)
    sol = gauss_with_inequalities(M, x0, A, b, H, h)
    assert np.allclose(sol.x, _enumerate(M, x0, A, b, H, h), atol=1e-9)
    _check_kkt(M, x0, A, b, H, h, sol)


def test_redundant_contacts_keep_every_impulse_pushing():
    # a bar (mass 1, inertia 1/12 of length 1: q = (y, theta)) landing flat on two
    # contacts at its ends plus a third, redundant one at its middle; y_dot- = -1
    M = np.diag([1.0, 1 / 12])
    x0 = np.array([-1.0, 0.0])
    H = np.array([[1.0, -0.5], [1.0, 0.5], [1.0, 0.0]])  # ends and middle: G of each gap
    sol = gauss_with_inequalities(M, x0, np.zeros((0, 2)), np.zeros(0), H, np.zeros(3))
    assert np.allclose(sol.x, [0.0, 0.0], atol=1e-12)  # plastic: the bar stops
    _check_kkt(M, x0, np.zeros((0, 2)), np.zeros(0), H, np.zeros(3), sol)
    assert abs(sol.lam.sum() - 1.0) < 1e-12  # the total impulse stops the unit momentum


def test_the_elastic_impact_reverses_the_normal_velocity():
    M = np.eye(2) * 2.0
    x0 = np.array([0.3, -1.5])
    e = 0.7
    H = np.array([[0.0, 1.0]])
    sol = gauss_with_inequalities(M, x0, np.zeros((0, 2)), np.zeros(0), H,
                                  np.array([-e * x0[1]]))
    assert np.allclose(sol.x, [0.3, e * 1.5], atol=1e-14)
    assert abs(sol.lam[0] - 2.0 * (1 + e) * 1.5) < 1e-12  # m (1 + e) v
    delta_T = 0.5 * (sol.x @ M @ sol.x - x0 @ M @ x0)
    assert delta_T < 0


def test_incompatible_inequalities_are_refused():
    with pytest.raises(InfeasibleContact):
        gauss_with_inequalities(np.eye(1), np.zeros(1), np.zeros((0, 1)), np.zeros(0),
                                np.array([[1.0], [-1.0]]), np.array([1.0, 0.0]))
