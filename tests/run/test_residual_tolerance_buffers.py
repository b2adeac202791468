"""The residual tolerances of a compiled run from two reused Jacobian buffers.

The tolerances need, per constraint, the largest |d phi_i / d q_j| (and |d g_k / d q_dot_j|)
over RESIDUAL_SCALE_SAMPLES samples. The compiled library once returned the Jacobians of all
those samples as one (K, m, n) stack: for the planar chain at N = 3000 that is 33 dense
3000 x 6000 arrays per Jacobian, whose fresh pages the kernel zeroed for about half of the
whole run's time. This guards, without timing anything, that the peak memory of the
tolerances stays a few m x n arrays whatever K is, and that the values are still the
definition's (a closed form for the chain: phi_i = |p_i - p_(i-1)|^2 - L^2).
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from tests.helpers import compiled_residual_inputs

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

CHAIN = Path(__file__).resolve().parents[2] / "specs" / "families" / "chain.yaml"
N_LINKS = 40
RTOL, ATOL = 1e-8, 1e-10
#: The tolerances' peak allocation, in dense m x n float64 arrays: two buffers, two running
#: maxima and slack for the small arrays (a (K, m, n) stack would be 2 K = 66 of them).
PEAK_DENSE_ARRAYS = 10


def _chain_tolerances(t, q, q_dot, rows):
    """(tol_phi, tol_g) of the chain from the closed-form gradient: row i of phi_q (and of
    d phi_dot / d q_dot, the same matrix) is 2 (dx, dy) at (x_i, y_i) and -2 (dx, dy) at
    (x_(i-1), y_(i-1)) with d = p_i - p_(i-1), p_0 = the pivot (no coordinate)."""
    N = q.shape[1] // 2
    p = np.concatenate([np.zeros((len(q), 1, 2)), q.reshape(len(q), N, 2)], axis=1)
    d = np.diff(p, axis=1)                               # (samples, N, 2)
    grad = np.max(np.abs(2.0 * d[rows]), axis=0)         # (N, 2): |entry| per link, axis
    q_typ, v_typ = np.max(np.abs(q), axis=0), np.max(np.abs(q_dot), axis=0)
    out = []
    for typ in (q_typ, v_typ):
        w = (ATOL + RTOL * typ).reshape(N, 2)
        tol = np.sum(grad * w, axis=1)
        tol[1:] += np.sum(grad[1:] * w[:-1], axis=1)     # the previous mass's columns
        out.append(np.maximum(tol, ATOL))
    return out


@pytest.mark.parametrize("n_links", [N_LINKS, 600])
def test_compiled_tolerances_use_reused_buffers_and_keep_their_values(monkeypatch, n_links):
    """At 40 links the maxima are dense; at 600 sparse (past SPARSE_MAX_MIN_ENTRIES): the
    tolerances are the closed form's in both."""
    from cdyn.engine.run import postprocess

    model, p, t, q, q_dot = compiled_residual_inputs(
        monkeypatch, CHAIN, overrides={"N": n_links}, t_end=0.3, rtol=RTOL, atol=ATOL)
    m, n = model.m, model.n
    assert (m, n) == (n_links, 2 * n_links)

    tracemalloc.start()
    try:
        tol_phi, tol_g = postprocess.residual_tolerances(model, p, t, q, q_dot,
                                                         RTOL, ATOL)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    dense = 8 * m * n
    K = len(sorted(set(np.linspace(0, len(t) - 1, min(len(t),
                                                        postprocess.RESIDUAL_SCALE_SAMPLES))
                       .astype(int))))
    assert K == postprocess.RESIDUAL_SCALE_SAMPLES  # enough samples for a stack to show
    assert peak < PEAK_DENSE_ARRAYS * dense, (
        f"peak {peak} B for K = {K} samples: more than {PEAK_DENSE_ARRAYS} m x n arrays")

    rows = sorted(set(np.linspace(0, len(t) - 1, K).astype(int)))
    expected_phi, expected_g = _chain_tolerances(t, q, q_dot, rows)
    np.testing.assert_allclose(tol_phi, expected_phi, rtol=1e-12)
    np.testing.assert_allclose(tol_g, expected_g, rtol=1e-12)
