"""The extreme eigenvalues of a sparse Gram matrix G = B B^T of narrow bandwidth, for the
full-rank test of a large family's constraint Jacobian at its initial state.

A family's A couples each constraint row with a few neighbouring rows only (the planar
chain's G is tridiagonal; a ring's is a cycle, banded after reordering), so LAPACK's
band eigensolver (``dsbevx``: an orthogonal reduction to tridiagonal form, then
bisection for the two wanted eigenvalues) costs O(m w^2) for bandwidth w, where the SVD
of B costs O(m^2 n) and Lanczos iterations on G converge slowly for its clustered
largest eigenvalues (about 57 000 ARPACK iterations, 8 s, at the chain of 3000 links).
"""

from __future__ import annotations

import numpy as np

#: Widest band (after a reverse Cuthill-McKee reordering) given to the band eigensolver;
#: wider Gram matrices are left to the Lanczos test and the SVD.
GRAM_BANDED_MAX_BANDWIDTH = 64
#: Most nonzeros (a fraction of the entries) for which B is treated as sparse.
SPARSE_GRAM_MAX_DENSITY = 0.05
#: lambda_min(B B^T) / lambda_max above which the rank is full beyond doubt: sigma_min /
#: sigma_max > 1e-3, far above RANK_RCOND, while the eigenvalues' rounding error is
#: about 1e-16 lambda_max.
GRAM_FULL_RANK_MARGIN = 1e-6
#: The same ratio when G's band eigenvalues decide it (:mod:`.banded_gram`): their
#: absolute error is about eps ||G||_1 <= (2 w + 1) eps lambda_max (w <= 64: < 3e-14
#: lambda_max), so 1e-10 is resolved, and sigma_min / sigma_max > 1e-5 is still far above
#: RANK_RCOND. The chain of N links has lambda_min / lambda_max ~ 1 / N^2 (7e-8 at 3000):
#: below GRAM_FULL_RANK_MARGIN, so without the band test its rank fell to the SVD.
BANDED_GRAM_FULL_RANK_MARGIN = 1e-10


def banded_extreme_eigenvalues(G) -> tuple[float, float] | None:
    """(lambda_min, lambda_max) of a symmetric sparse G (m, m), each to an absolute
    accuracy of about eps ||G||_1 (LAPACK's default ``abstol`` of the bisection), or None
    when G's band is wider than GRAM_BANDED_MAX_BANDWIDTH even after reordering.

    A symmetric permutation P G P^T has the same eigenvalues, so the band is measured
    first as given and then after a reverse Cuthill-McKee ordering of G's graph."""
    from scipy import sparse

    G = sparse.csr_matrix(G)
    m = G.shape[0]
    coo = G.tocoo()
    width = int(np.abs(coo.row - coo.col).max(initial=0))
    if width > GRAM_BANDED_MAX_BANDWIDTH:
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        order = reverse_cuthill_mckee(G, symmetric_mode=True)
        coo = G[order][:, order].tocoo()
        width = int(np.abs(coo.row - coo.col).max(initial=0))
        if width > GRAM_BANDED_MAX_BANDWIDTH:
            return None
    lower = coo.row >= coo.col
    band = np.zeros((width + 1, m))  # LAPACK's lower band storage: band[i - j, j] = G[i, j]
    band[(coo.row - coo.col)[lower], coo.col[lower]] = coo.data[lower]
    from scipy.linalg import eigvals_banded

    low = eigvals_banded(band, lower=True, select="i", select_range=(0, 0))
    high = eigvals_banded(band, lower=True, select="i", select_range=(m - 1, m - 1))
    return float(low[0]), float(high[0])


def clearly_full_rank(B: np.ndarray) -> float | None:
    """sigma_max(B) when B (m, n), m <= n, sparse, has full row rank beyond doubt, else
    None (decide by the SVD): :func:`clearly_full_rank_sparse` of B's nonzeros."""
    m, n = B.shape
    nonzeros = int(np.count_nonzero(B))
    if m > n or m < 3 or nonzeros > SPARSE_GRAM_MAX_DENSITY * B.size:
        return None
    from scipy import sparse

    return clearly_full_rank_sparse(sparse.csr_matrix(B))


def clearly_full_rank_sparse(S) -> float | None:
    """sigma_max(S) when the sparse S (m, n) (scipy CSR, its explicit zeros eliminated:
    then the same matrix as ``csr_matrix`` of its dense array) has full row rank beyond
    doubt, else None (decide by the SVD).

    The extreme eigenvalues of the sparse Gram matrix G = S S^T (m, m): by LAPACK's band
    eigensolver when G is banded (bandwidth w <= GRAM_BANDED_MAX_BANDWIDTH, possibly
    after reordering; full rank when lambda_min > BANDED_GRAM_FULL_RANK_MARGIN
    lambda_max), else by Lanczos, the smallest by shift-invert at 0 (a sparse LU of G; a
    singular G fails it: None), full rank when lambda_min > GRAM_FULL_RANK_MARGIN
    lambda_max; sigma_max = sqrt(lambda_max). O(m w^2), resp. O(nonzeros) per Lanczos
    iteration, for a family's banded A, where the SVD is O(m^2 n).
    """
    m, n = S.shape
    if m > n or m < 3 or S.nnz > SPARSE_GRAM_MAX_DENSITY * m * n:
        return None
    from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigsh

    G = (S @ S.T).tocsc()
    extremes = banded_extreme_eigenvalues(G)
    if extremes is not None:  # exact to eps ||G||, O(m w^2): no Lanczos needed
        lam_min, lam_max = extremes
        if np.isfinite(lam_max) and lam_max > 0 and \
                lam_min > BANDED_GRAM_FULL_RANK_MARGIN * lam_max:
            return float(np.sqrt(lam_max))
        return None
    try:
        lam_max = float(eigsh(G, k=1, which="LA", return_eigenvectors=False)[0])
        lam_min = float(eigsh(G, k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0])
    except (ArpackNoConvergence, ArpackError, RuntimeError, ValueError):
        return None
    if not (np.isfinite(lam_max) and lam_max > 0 and lam_min > GRAM_FULL_RANK_MARGIN * lam_max):
        return None
    return float(np.sqrt(lam_max))
