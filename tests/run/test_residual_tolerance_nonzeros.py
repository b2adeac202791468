"""The residual tolerances' Jacobian maxima over A's structural nonzeros only.

The tolerances need the elementwise maximum of |phi_q| and of |d [phi_dot; psi] / d q_dot|
over RESIDUAL_SCALE_SAMPLES states. Taken over the whole dense (m, n) arrays, that was
O(m n) a state (|J| and the maximum of every entry, mostly zeros) and 1.6 s of CPU of a
warm run of the chain at 3000 links. This guards, by the sizes of the arrays the maxima are taken
over (no timing), that each state costs its nonzeros; that the result is the dense
definition's bit for bit (the tolerances and metrics of every run depend on it); and that
the descriptor's pattern, which says where the nonzeros are, is exactly where the
generated functions write (a reader of another layout would miss entries).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from tests.helpers import compiled_residual_inputs

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
N_LINKS = 40


def _dense_maxima(model, p, t, q, q_dot):
    """The definition: fresh dense Jacobians at every state, |.|, np.fmax from zeros."""
    phi_max, g_max = np.zeros((model.h, model.n)), np.zeros((model.m, model.n))
    for k in range(len(t)):
        phi_max = np.fmax(phi_max, np.abs(model.position_constraints(t[k], q[k], q_dot[k],
                                                                     p)[1]))
        g_max = np.fmax(g_max, np.abs(model.velocity_constraints(t[k], q[k], q_dot[k], p)[1]))
    return phi_max, g_max


def _written(fn, library, t, q, q_dot, p, rows):
    """Flat indices of the entries ``fn`` writes, found with a sentinel-filled buffer."""
    from cdyn.engine.compiled.jacobian_max import WRITTEN_SENTINEL

    J = np.empty((rows, library.n))
    J.view(np.uint64).fill(WRITTEN_SENTINEL)
    out = np.zeros(max(rows, 1))
    library._call(fn, t, q, q_dot, p, out, J)
    return np.flatnonzero(J.reshape(-1).view(np.uint64) != WRITTEN_SENTINEL)


#: Links of a chain whose maxima (N x 2N = 720,000 entries) are past SPARSE_MAX_MIN_ENTRIES.
N_LINKS_SPARSE = 600


@pytest.mark.parametrize("n_links", [N_LINKS, N_LINKS_SPARSE])
def test_chain_maxima_are_the_dense_ones_over_nonzeros_only(monkeypatch, n_links):
    """At 40 links the maxima are dense arrays; at 600 a sparse matrix of the written
    entries (its product with a vector in the tolerances then costs its nonzeros, where
    the dense one read all m n entries): in both, the dense definition bit for bit."""
    from cdyn.engine.compiled.jacobian_max import SPARSE_MAX_MIN_ENTRIES

    model, p, t, q, q_dot = compiled_residual_inputs(monkeypatch, CHAIN,
                                                     overrides={"N": n_links}, t_end=0.3)
    rows = np.linspace(0, len(t) - 1, 33).astype(int)
    t, q, q_dot = t[rows], q[rows], q_dot[rows]
    nnz = 4 * n_links - 2  # row i: (x, y) of links i and i - 1; the first meets the pivot
    sizes = []
    fmax = np.fmax

    def counting_fmax(a, b, *args, **kwargs):
        sizes.append(np.size(b))
        return fmax(a, b, *args, **kwargs)

    monkeypatch.setattr(np, "fmax", counting_fmax)
    phi_max, g_max = model.constraint_jacobian_max(t, q, q_dot, p)
    monkeypatch.setattr(np, "fmax", fmax)
    assert len(sizes) == 2 * len(t)  # one maximum per Jacobian and state ...
    assert max(sizes) == nnz  # ... over the nonzeros, not the m n = 2 N**2 entries
    sparse = model.m * model.n >= SPARSE_MAX_MIN_ENTRIES
    assert sparse == (n_links == N_LINKS_SPARSE)
    for maxima in (phi_max, g_max):
        assert hasattr(maxima, "toarray") == sparse
        if sparse:
            assert maxima.nnz == nnz
    want_phi, want_g = _dense_maxima(model, p, t, q, q_dot)
    dense = (lambda a: a.toarray()) if sparse else np.asarray
    assert dense(phi_max).tobytes() == want_phi.tobytes()
    assert dense(g_max).tobytes() == want_g.tobytes()


@pytest.mark.parametrize("spec, kwargs", [
    (CHAIN, {"overrides": {"N": 7}, "t_end": 0.1}),
    (ROOT / "specs" / "families" / "ring.yaml", {"overrides": {"N": 6}, "t_end": 0.1}),
    (ROOT / "specs" / "paper" / "ex06b_holonomic_plus_nonholonomic.yaml", {"t_end": 0.2}),
    (ROOT / "specs" / "contact" / "chain_drop.yaml", {"t_end": 0.2}),
])
def test_descriptor_pattern_is_where_the_jacobians_are_written(monkeypatch, spec, kwargs):
    """The template family's run-time pattern, a periodic one, a generated model's static
    one (holonomic and nonholonomic rows) and a model with unilateral rows (its run's
    library: the rows off), read from the descriptor, against the entries the generated
    functions write; and the maxima against the definition."""
    from cdyn.engine.compiled.jacobian_max import structural_pattern

    model, p, t, q, q_dot = compiled_residual_inputs(monkeypatch, spec, **kwargs)
    library = model.library
    pattern = structural_pattern(library.md, library.n, library.m, library.h)
    assert pattern is not None
    rows_of, flat = pattern
    k = len(t) // 2
    velocity = _written(library.model_lib.cdyn_velocity_jac, library, t[k], q[k], q_dot[k],
                        p, library.m)
    position = _written(library.model_lib.cdyn_position_jac, library, t[k], q[k],
                        np.zeros(library.n), p, library.h)
    np.testing.assert_array_equal(velocity, flat)
    np.testing.assert_array_equal(position, flat[rows_of < library.h])
    phi_max, g_max = model.constraint_jacobian_max(t, q, q_dot, p)
    want_phi, want_g = _dense_maxima(model, p, t, q, q_dot)
    assert phi_max.tobytes() == want_phi.tobytes()
    assert g_max.tobytes() == want_g.tobytes()


def _resident_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS line")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="Linux /proc only")
def test_reading_the_lazy_zeros_makes_no_memory_resident():
    """The maxima and the Jacobians' buffers are lazily zeroed mappings that the
    tolerances then multiply by a vector, reading every entry. As a shared anonymous
    mapping (Python's default) each page read was allocated: at the ring's 10000 masses
    the two (10000, 20000) maxima made 3.2 GB resident. A private mapping reads the
    kernel's zero page; 256 MB of zeros read here must stay far below 256 MB resident."""
    from cdyn.engine.compiled.jacobian_max import lazy_zeros

    zeros = lazy_zeros(2048, 16384)                      # 256 MB of float64
    before = _resident_mb()
    product = zeros @ np.ones(16384)
    total = float(zeros.sum())
    grown = _resident_mb() - before
    assert total == 0.0 and not product.any()
    assert grown < 64.0, f"{grown:.0f} MB resident after reading 256 MB of lazy zeros"
    zeros[::64, ::512] = 1.0                             # a written page is ordinary memory
    assert float(zeros.sum()) == 32.0 * 32.0
