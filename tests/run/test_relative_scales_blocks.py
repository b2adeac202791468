"""The invariant gradient behind the invariant-drift scale, evaluated a block of columns
at a time.

Guards two things: the gradient's maximum equals a forward difference written out here
column by column, whatever the block size (the blocks split the columns j of one
(2n + 1) K 2n stack that a family of 1000 beads made 8 GB); and the memory of one update
stays bounded by the block, not by (2n)^2 K (traced allocations, no timing).
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from cdyn.engine.run import relative_scales
from cdyn.engine.run.relative_scales import GRADIENT_RELATIVE_STEP, RelativeScales


def angular_momentum(t, q, q_dot):
    """I = sum_i x_i y_dot_i - y_i x_dot_i and I2 = t * sum q^2 (two invariants), rows."""
    x, y = q[:, 0::2], q[:, 1::2]
    xd, yd = q_dot[:, 0::2], q_dot[:, 1::2]
    return np.column_stack([np.sum(x * yd - y * xd, axis=1),
                            t * np.sum(q * q, axis=1)])


def written_out(t, y, n, rows):
    """max over rows of |(I(y + h_j e_j) - I(y)) / h_j| for every column j, one by one."""
    best = np.zeros((2, 2 * n))
    for r in rows:
        base = angular_momentum(t[r:r + 1], y[r:r + 1, :n], y[r:r + 1, n:])[0]
        for j in range(2 * n):
            h = GRADIENT_RELATIVE_STEP * max(1.0, abs(y[r, j]))
            moved = y[r].copy()
            moved[j] += h
            value = angular_momentum(t[r:r + 1], moved[None, :n], moved[None, n:])[0]
            best[:, j] = np.maximum(best[:, j], np.abs((value - base) / h))
    return best


@pytest.mark.parametrize("block_doubles", [1, 37, 1 << 24])
def test_gradient_max_is_the_forward_difference_at_any_block_size(monkeypatch,
                                                                 block_doubles):
    monkeypatch.setattr(relative_scales, "GRADIENT_BLOCK_DOUBLES", block_doubles)
    rng = np.random.default_rng(7)
    n, samples = 6, 9
    t = np.linspace(0.0, 2.0, samples)
    y = rng.normal(scale=3.0, size=(samples, 2 * n))
    scales = RelativeScales(n, 2, samples)
    rows = scales.rows(0, samples)
    scales.update_invariants(t, y[:, :n], y[:, n:], angular_momentum, rows)
    expected = written_out(t, y, n, rows)
    np.testing.assert_allclose(scales.gradient_max, expected, rtol=1e-12, atol=0.0)
    # the angular momentum's gradient is exact: |dI/dx_i| = |y_dot_i| etc.
    yd_max = np.abs(y[rows][:, n + 1::2]).max(axis=0)
    np.testing.assert_allclose(scales.gradient_max[0, 0:n:2], yd_max, rtol=1e-6)


def test_update_memory_is_bounded_by_the_block(monkeypatch):
    block_doubles = 1 << 18        # 2 MB of moved states per call
    monkeypatch.setattr(relative_scales, "GRADIENT_BLOCK_DOUBLES", block_doubles)
    n, samples = 400, 64           # all columns at once: 801 * 64 * 800 doubles = 328 MB
    t = np.linspace(0.0, 1.0, samples)
    y = np.random.default_rng(3).normal(size=(samples, 2 * n))
    scales = RelativeScales(n, 2, samples)
    rows = scales.rows(0, samples)
    tracemalloc.start()
    try:
        scales.update_invariants(t, y[:, :n], y[:, n:], angular_momentum, rows)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # a few copies of one block (the stack, the moved q and q_dot, the products) plus
    # the K x 2n arrays; far below the 328 MB of the single stack
    assert peak < 12 * 8 * block_doubles + 40 * 8 * samples * 2 * n
