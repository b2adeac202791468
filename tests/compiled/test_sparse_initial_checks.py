"""The cold setup of a large family without its dense M and A.

At the chain of 3000 links (n = 6000, m = 3000) the initial checks and the rank
calibration used to make M (n x n, 288 MB) and A (m x n, 144 MB) dense from the compiled
library, and the constraint Jacobians in huge pages zeroed whole: about 2 s of a 2.4 s
setup. Now M is made only where it is used, the Jacobians go into lazily zeroed mappings
(the generated functions write only A's nonzeros), and the rank calibration reads A's
structural nonzeros (``cdyn_constraint_nonzeros``). These tests guard that the values are
those of the dense path and of the chain's closed form, and (by refusing the dense calls,
not by timing) that the setup no longer makes the dense arrays.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.model.family_template import templated_family
from cdyn.engine.numeric.dynamics import RANK_VALUES_FIRST_ABOVE, ConstrainedDynamics
from cdyn.engine.numeric.family_model import FamilyModel
from cdyn.engine.spec.document import load_spec
from tests.helpers import SPECS

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

CHAIN = SPECS / "families" / "chain.yaml"


def _chain_library(N):
    from cdyn.engine.compiled.build import build_family

    spec = load_spec(CHAIN, overrides={"N": str(N)})
    template, why = templated_family(spec)
    assert template is not None, why
    family = FamilyModel(spec, template)
    return family, build_family(family)


def _straight_chain(N, angle=-np.pi / 6):
    """q of the chain on a straight line at ``angle`` (unit links, pivot at the origin)."""
    k = np.arange(1, N + 1)
    q = np.zeros(2 * N)
    q[0::2], q[1::2] = k * np.cos(angle), k * np.sin(angle)
    return q


def test_constraint_nonzeros_are_the_dense_A_s_entries(fresh_library_cache):
    """Chain N = 9 at a random state: the (rows, columns, values) the library reads from
    the descriptor are every nonzero of the dense A of ``terms`` with its value, and the
    closed form's A (link k's row: 2 (x_k - x_(k-1), y_k - y_(k-1)) at mass k, its
    negative at mass k - 1)."""
    N = 9
    family, library = _chain_library(N)
    rng = np.random.default_rng(11)
    q, q_dot = rng.normal(size=2 * N), rng.normal(size=2 * N)
    rows, cols, values = library.constraint_nonzeros(0.3, q, q_dot, family.p)
    assert len(rows) == len(cols) == len(values) == 4 * N - 2
    A_dense = library.terms(0.3, q, q_dot, family.p)[2]
    scattered = np.zeros_like(A_dense)
    scattered[rows, cols] = values
    np.testing.assert_array_equal(scattered, A_dense)
    x, y = q[0::2], q[1::2]
    dx, dy = np.diff(x, prepend=0.0), np.diff(y, prepend=0.0)
    A_ref = np.zeros((N, 2 * N))
    for k in range(N):
        A_ref[k, 2 * k:2 * k + 2] = 2 * dx[k], 2 * dy[k]
        if k:
            A_ref[k, 2 * k - 2:2 * k] = -2 * dx[k], -2 * dy[k]
    np.testing.assert_allclose(scattered, A_ref, rtol=1e-14, atol=1e-14)


def test_large_chain_rank_calibration_reads_A_sparse(fresh_library_cache, monkeypatch):
    """Chain N = 800 on a straight line (m n = 1.28e6 entries, above the size where the
    rank is decided without the full SVD): the calibration from A's nonzeros is the dense
    path's (same rank, kind and sigma_max: the same Gram matrix goes to the same band
    eigensolver) and the closed form's sigma_max = 2 sqrt(lambda_max(T)), T =
    tridiag(-1, 2, -1) with T[0, 0] = 1, lambda_max = 2 - 2 cos((2N - 1) pi / (2N + 1));
    the sparse read never calls the dense ``terms``."""
    N = 800
    family, library = _chain_library(N)
    assert N * 2 * N > RANK_VALUES_FIRST_ABOVE
    q, q_dot = _straight_chain(N), np.zeros(2 * N)
    dense = ConstrainedDynamics(family, family.p, terms=library.terms)
    want = dense.calibrate_rank(0.0, q, q_dot)

    def refuse(*args):
        raise AssertionError("the dense terms were made for the rank calibration")

    sparse = ConstrainedDynamics(family, family.p, terms=refuse,
                                 constraint_nonzeros=library.constraint_nonzeros)
    got = sparse.calibrate_rank(0.0, q, q_dot)
    assert (got.rank, got.kind) == (want.rank, want.kind) == (N, "full")
    assert got.scale == want.scale
    lam_max = 2 - 2 * np.cos((2 * N - 1) * np.pi / (2 * N + 1))
    assert got.scale == pytest.approx(2 * np.sqrt(lam_max), rel=1e-12)


def test_large_chain_dynamics_with_the_sparse_reader_are_not_a_rank_calibration(
        fresh_library_cache):
    """Chain N = 800 (m n above RANK_VALUES_FIRST_ABOVE) with the sparse reader, as a
    compiled run builds its dynamics: the acceleration and the multipliers are those of
    the equations of motion, not the rank calibration's shortcut. (The shortcut was once
    pasted into every method that made the dense terms: a run of the chain from 708
    links with ``output: {include: [q_ddot]}`` or multipliers then failed in its
    post-processing.) Checked against the closed form at a moving state: with
    d_k = p_k - p_(k-1) (p_0 the pivot), each link's d_k . (a_k - a_(k-1)) = -|v_k -
    v_(k-1)|^2 (phi_ddot = 0), and M = I: q_ddot - Q = A^T lam, with A's row k
    2 d_k at mass k and -2 d_k at mass k - 1."""
    N = 800
    family, library = _chain_library(N)
    q = _straight_chain(N)
    rng = np.random.default_rng(5)
    v = rng.normal(size=(N, 2))
    d = np.diff(np.vstack([np.zeros(2), q.reshape(N, 2)]), axis=0)       # (N, 2)
    v -= (np.sum(v * d, axis=1) / np.sum(d * d, axis=1))[:, None] * d    # keep |d_k|: v
    q_dot = np.cumsum(v, axis=0).reshape(-1)                             # relative rates
    dynamics = ConstrainedDynamics(family, family.p, terms=library.terms,
                                   constraint_nonzeros=library.constraint_nonzeros)
    dynamics.calibrate_rank(0.0, q, q_dot)
    q_ddot = dynamics.acceleration(0.0, q, q_dot).q_ddot
    lam, Qc = dynamics.multipliers(0.0, q, q_dot)
    assert q_ddot.shape == Qc.shape == (2 * N,) and lam.shape == (N,)
    a = np.diff(np.vstack([np.zeros(2), q_ddot.reshape(N, 2)]), axis=0)
    dv = np.diff(np.vstack([np.zeros(2), q_dot.reshape(N, 2)]), axis=0)
    np.testing.assert_allclose(np.sum(d * a, axis=1), -np.sum(dv * dv, axis=1),
                               rtol=0, atol=1e-8 * (1 + np.max(np.sum(dv * dv, axis=1))))
    Q = np.tile([0.0, -9.81], N)
    A_T_lam = np.zeros((N + 1, 2))
    A_T_lam[1:] += 2 * lam[:, None] * d
    A_T_lam[:-1] -= 2 * lam[:, None] * d
    np.testing.assert_allclose(Qc, A_T_lam[1:].reshape(-1), rtol=0, atol=1e-9)
    np.testing.assert_allclose(q_ddot - Q, Qc, rtol=0, atol=1e-6)


def test_a_dependent_large_chain_falls_back_to_the_dense_calibration(fresh_library_cache):
    """Chain N = 800 with mass 2 on mass 1 (link 2 of length 0: its row of A vanishes):
    the sparse test cannot show full rank, so the dense path decides, and the calibration
    is the dense path's alone (rank N - 1)."""
    N = 800
    family, library = _chain_library(N)
    q = _straight_chain(N)
    q[2:4] = q[0:2]  # mass 2 on mass 1: link 2 has zero length, its gradient vanishes
    q[4:] -= np.array([np.cos(-np.pi / 6), np.sin(-np.pi / 6)] * (N - 2))
    q_dot = np.zeros(2 * N)
    dense = ConstrainedDynamics(family, family.p, terms=library.terms)
    want = dense.calibrate_rank(0.0, q, q_dot)
    both = ConstrainedDynamics(family, family.p, terms=library.terms,
                               constraint_nonzeros=library.constraint_nonzeros)
    got = both.calibrate_rank(0.0, q, q_dot)
    assert want.rank == N - 1
    assert (got.rank, got.kind, got.scale) == (want.rank, want.kind, want.scale)


def test_large_chain_initial_state_makes_no_dense_mass(fresh_library_cache, monkeypatch):
    """The consistent start of the chain at N = 800 (M = I, the given positions and
    velocities satisfy the constraints) makes no M: the library's dense terms are refused
    and the initial state is still the given one with zero residuals."""
    from cdyn.engine.compiled.library_model import LibraryModel
    from cdyn.engine.numeric.initial import consistent_initial_state

    N = 800
    family, library = _chain_library(N)
    model = LibraryModel(family, library)

    def refuse(*args):
        raise AssertionError("the dense M was made for a consistent start")

    monkeypatch.setattr(library, "terms", refuse)
    state = consistent_initial_state(model)
    np.testing.assert_allclose(state.q0, _straight_chain(N), rtol=0, atol=1e-12)
    assert not state.moved and max(state.residuals.values()) < 1e-9
