"""The initial full-rank test of a long chain's A without the SVD or Lanczos iterations.

The chain of N links (n = 2N Cartesian coordinates) has G = A A^T = 4 T on a straight
line, T the path matrix tridiag(-1, 2, -1) with T[0, 0] = 1 (the first link meets the
fixed pivot): lambda_k(T) = 2 - 2 cos((2k - 1) pi / (2N + 1)), k = 1..N, so
lambda_min / lambda_max ~ (pi / 2N)^2 / 4, below the Lanczos test's margin of 1e-6 from
N of about 800 on. Such a rank was then decided by the dense SVD, O(N^3): 18 s of a 24 s
warm run at N = 3000. This guards, by counting calls rather than timing, that a banded G
is decided by the band eigensolver alone, and that its sigma_max is the closed form's.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdyn.engine.numeric import banded_gram, dynamics
from cdyn.engine.numeric.banded_gram import banded_extreme_eigenvalues, clearly_full_rank


def _straight_chain_A(N: int, angle: float = -np.pi / 6) -> np.ndarray:
    """A (N, 2N) of the chain on a straight line: row i = 2 (u at link i, -u at i - 1)."""
    u = np.array([np.cos(angle), np.sin(angle)])
    A = np.zeros((N, 2 * N))
    for i in range(N):
        A[i, 2 * i:2 * i + 2] = 2 * u
        if i:
            A[i, 2 * i - 2:2 * i] = -2 * u
    return A


def _closed_form_eigenvalues(N: int) -> np.ndarray:
    """The eigenvalues of G = 4 T, ascending."""
    k = np.arange(1, N + 1)
    return np.sort(4 * (2 - 2 * np.cos((2 * k - 1) * np.pi / (2 * N + 1))))


def test_the_closed_form_is_the_chains_spectrum():
    """The reference itself, against numpy on a small chain."""
    A = _straight_chain_A(12)
    np.testing.assert_allclose(np.linalg.eigvalsh(A @ A.T), _closed_form_eigenvalues(12),
                               rtol=1e-13, atol=1e-13)


def test_long_chain_is_full_rank_by_its_band_without_svd_or_lanczos(monkeypatch):
    N = 1500
    A = _straight_chain_A(N)
    assert A.size > dynamics.RANK_VALUES_FIRST_ABOVE  # the large-system path
    exact = _closed_form_eigenvalues(N)
    assert exact[0] / exact[-1] < banded_gram.GRAM_FULL_RANK_MARGIN  # Lanczos' margin fails

    def refuse(*args, **kwargs):
        raise AssertionError("a banded Gram matrix needs neither the SVD nor Lanczos")

    import scipy.sparse.linalg

    monkeypatch.setattr(np.linalg, "svd", refuse)
    monkeypatch.setattr(scipy.sparse.linalg, "eigsh", refuse)
    sigma_max = clearly_full_rank(A)
    assert sigma_max is not None
    assert abs(sigma_max - np.sqrt(exact[-1])) <= 1e-13 * np.sqrt(exact[-1])


def test_band_eigenvalues_match_the_closed_form_and_survive_a_reordering():
    """The chain's G as given (bandwidth 1) and under a random symmetric permutation
    (bandwidth ~ N until reverse Cuthill-McKee restores a narrow band)."""
    from scipy import sparse

    N = 400
    A = _straight_chain_A(N)
    G = sparse.csr_matrix(A @ A.T)
    exact = _closed_form_eigenvalues(N)
    order = np.random.default_rng(3).permutation(N)
    for matrix in (G, G[order][:, order]):
        low, high = banded_extreme_eigenvalues(matrix)
        # absolute accuracy of the bisection: about eps ||G||_1 = eps * 16
        assert abs(low - exact[0]) <= 1e-13 * exact[-1]
        assert abs(high - exact[-1]) <= 1e-13 * exact[-1]


def test_wide_band_is_left_to_the_other_tests():
    from scipy import sparse

    dense = np.random.default_rng(1).normal(size=(150, 150))
    assert banded_extreme_eigenvalues(sparse.csr_matrix(dense @ dense.T)) is None


@pytest.mark.parametrize("factor", [0.0, 1e-7])
def test_a_dependent_or_nearly_dependent_row_is_not_clearly_full_rank(factor):
    """A repeated row (rank N - 1) and a row that nearly repeats its neighbour
    (sigma_min / sigma_max ~ 1e-8: lambda ratio 1e-16, below the band margin): None."""
    A = _straight_chain_A(1500)
    A[7] = A[6]
    A[7, 14] = factor
    assert clearly_full_rank(A) is None
