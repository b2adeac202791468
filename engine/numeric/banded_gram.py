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
