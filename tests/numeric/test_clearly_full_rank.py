"""The sparse full-rank test of a large constraint Jacobian (the initial rank calibration
of a family of thousands of links). The reference is numpy's SVD of the same matrix."""

from __future__ import annotations

import numpy as np

from cdyn.engine.numeric.banded_gram import clearly_full_rank


def _chain_like(m: int, seed: int = 0) -> np.ndarray:
    """A (m, 2m) with the chain's pattern: row i couples links i-1 and i (x and y)."""
    rng = np.random.default_rng(seed)
    B = np.zeros((m, 2 * m))
    for i in range(m):
        B[i, 2 * i:2 * i + 2] = rng.normal(size=2) + 2.0
        if i:
            B[i, 2 * i - 2:2 * i] = -rng.normal(size=2)
    return B


def test_sigma_max_of_a_sparse_full_rank_matrix_is_the_svd_s():
    B = _chain_like(400)
    want = np.linalg.svd(B, compute_uv=False).max()
    got = clearly_full_rank(B)
    assert got is not None and abs(got - want) <= 1e-12 * want


def test_rank_deficient_nearly_deficient_and_dense_matrices_are_left_to_the_svd():
    """A repeated row (rank m - 1), a row nearly repeated (sigma_min / sigma_max ~ 1e-9,
    full rank for the SVD's cut-off but not beyond doubt) and a dense matrix: None."""
    B = _chain_like(400)
    repeated = B.copy()
    repeated[7] = repeated[6]
    nearly = B.copy()
    nearly[7] = nearly[6] * (1 + 1e-9)
    nearly[7, 14] = 1e-9
    dense = np.random.default_rng(1).normal(size=(100, 200))
    for matrix in (repeated, nearly, dense):
        assert clearly_full_rank(matrix) is None
