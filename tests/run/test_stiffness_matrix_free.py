"""The stiffness diagnostic's matrix-free spectral radius (large first-order systems).

The reference is numpy's dense eigenvalues of the Jacobian, computed here from the matrix
itself; the matrix-free estimate sees only evaluations of f."""

from __future__ import annotations

import numpy as np

from cdyn.engine.integrate.audits import STIFFNESS_EIGS_TOL, spectral_radius_matrix_free


def test_linear_system_spectral_radius_equals_the_dense_eigenvalues():
    """f(t, y) = J y + c with a random nonsymmetric J (60 x 60): the estimate is
    |lambda|max to ARPACK's tolerance, at any y."""
    rng = np.random.default_rng(7)
    J = rng.normal(size=(60, 60))
    c = rng.normal(size=60)
    want = float(np.abs(np.linalg.eigvals(J)).max())
    for y in (np.zeros(60), 100 * rng.normal(size=60)):
        got = spectral_radius_matrix_free(lambda t, y: J @ y + c, 0.0, y)
        assert abs(got - want) <= 10 * STIFFNESS_EIGS_TOL * want


def test_nonlinear_system_uses_the_jacobian_at_the_state():
    """f(t, y) = -4 y**3 (elementwise): J = diag(-12 y**2), radius 12 max y**2 = 48."""
    y = np.linspace(0.5, 2.0, 200)
    got = spectral_radius_matrix_free(lambda t, y: -4.0 * y**3, 0.0, y)
    assert abs(got - 48.0) <= 10 * STIFFNESS_EIGS_TOL * 48.0
