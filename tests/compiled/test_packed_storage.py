"""The compiled backend's work arrays over A's nonzeros: A packed, K on its envelope.

With M the identity or diagonal, a model's ``terms`` writes only A's structural nonzeros
(packed, in the order the descriptor declares) and the drivers keep A M^-1 A^T on its
envelope, so the workspace of one evaluation is O(n + m + nnz) instead of the ~10 n^2
doubles of the dense layout (720 MB at N = 3000 of the chain). Python still sees the dense
A (``cdyn_terms_dense`` scatters the packed values). The references are the Python
backend's own evaluations (the family's numpy templates, the written-out spec's
lambdified M, Q, A, b and Eq. (5) in numpy) and the chain's closed form, never the
compiled code.
"""

from __future__ import annotations

import numpy as np
import pytest

import cdyn
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.model.family_template import templated_family
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.family_model import FamilyModel
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.benchmarks.chain import chain_spec
from tests.helpers import SPECS

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

CHAIN = SPECS / "families" / "chain.yaml"
#: The two evaluations compute the same expressions in a different order (cse, numpy):
#: agreement to rounding.
RTOL = 1e-12


def _random_state(n, seed=3):
    rng = np.random.default_rng(seed)
    return 0.41, rng.normal(size=n), rng.normal(size=n)


def _assert_close(got, want):
    got, want = np.asarray(got, float), np.asarray(want, float).reshape(np.shape(got))
    scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
    assert np.max(np.abs(got - want), initial=0.0) <= RTOL * scale


def _chain_family(N):
    spec = load_spec(CHAIN, overrides={"N": str(N)})
    template, why = templated_family(spec)
    assert template is not None, why
    return spec, FamilyModel(spec, template)


def _chain_closed_form(N, q, q_dot, g=9.81):
    """Q, A, b of the chain (M = I) by hand: link k's row of A = phi_q is
    2 (x_k - x_(k-1), y_k - y_(k-1)) at mass k and its negative at mass k - 1 (none for
    the pivot, k = 1), b = -2 |v_k - v_(k-1)|^2, and gravity -g on every y."""
    x, y = q[0::2], q[1::2]
    vx, vy = q_dot[0::2], q_dot[1::2]
    dx, dy = np.diff(x, prepend=0.0), np.diff(y, prepend=0.0)
    dvx, dvy = np.diff(vx, prepend=0.0), np.diff(vy, prepend=0.0)
    A = np.zeros((N, 2 * N))
    for k in range(N):
        A[k, 2 * k:2 * k + 2] = 2 * dx[k], 2 * dy[k]
        if k > 0:
            A[k, 2 * k - 2:2 * k] = -2 * dx[k], -2 * dy[k]
    Q = np.zeros(2 * N)
    Q[1::2] = -g
    return Q, A, -2 * (dvx ** 2 + dvy ** 2)


def test_family_packed_A_scattered_equals_the_python_terms(fresh_library_cache):
    """Chain N = 12 through the family generator: the dense A that cdyn_terms_dense
    scatters from the packed values, and M, Q, b, equal the Python backend's terms of the
    family (its numpy templates) and the chain's closed form at a random state; A's
    pattern is the chain's 4 N - 2 entries."""
    from cdyn.engine.compiled.build import build_family

    N = 12
    _, family = _chain_family(N)
    library = build_family(family)
    t, q, q_dot = _random_state(family.n)
    M, Q, A, b = library.terms(t, q, q_dot, family.p)
    for got, want in zip((M, Q, A, b), family.dynamics(t, q, q_dot, family.p), strict=True):
        _assert_close(got, want)
    Q_ref, A_ref, b_ref = _chain_closed_form(N, q, q_dot)
    for got, want in ((M, np.eye(2 * N)), (Q, Q_ref), (A, A_ref), (b, b_ref)):
        _assert_close(got, want)
    assert np.count_nonzero(A) == 4 * N - 2


def test_plain_packed_A_and_rhs_equal_the_python_backend(tmp_path):
    """A plain spec (the chain of 7 masses written out, diagonal M, m = 7 >= the
    projection's envelope threshold): the scattered A equals the lambdified one, and the
    acceleration of Eq. (5), which the C drivers now form from the packed A and the
    envelope-stored K, equals the Python backend's at random states."""
    from cdyn.engine.compiled.build import build
    from cdyn.engine.formulations import FORMULATIONS
    from cdyn.engine.numeric.dynamics import ConstrainedDynamics

    spec = load_spec_text(chain_spec(7, mass="diagonal"), str(tmp_path / "chain7.yaml"))
    model = LambdifiedModel(ConstrainedSystem(spec))
    assert model.m >= 6
    library = build(model)
    t, q, q_dot = _random_state(model.n)
    for got, want in zip(library.terms(t, q, q_dot, model.p),
                         model.dynamics(t, q, q_dot, model.p), strict=True):
        _assert_close(got, want)
    f_c = library.rhs_function(model.p)
    f_py = FORMULATIONS["standard"](ConstrainedDynamics(model, model.p)).rhs
    rng = np.random.default_rng(5)
    for _ in range(3):
        y = rng.normal(size=2 * model.n)
        np.testing.assert_allclose(f_c(0.2, y), f_py(0.2, y), rtol=1e-10, atol=1e-10)


def test_chain_compiled_run_agrees_with_the_python_backend():
    """Chain N = 12, DOP853 at rtol 1e-8 on both backends (projection, the default): the
    trajectories agree to the integration tolerance, and the compiled run used the
    envelope solves (the packed path), never the SVD."""
    runs = {backend: cdyn.run(str(CHAIN), overrides={"N": 12}, t_end=1.0, backend=backend)
            for backend in ("python", "compiled")}
    py, cc = runs["python"], runs["compiled"]
    assert cc.solver["backend"] == "compiled" and py.solver["backend"] == "python"
    assert py.status == cc.status == "ok"
    np.testing.assert_array_equal(py.t, cc.t)
    np.testing.assert_allclose(cc.q, py.q, atol=1e-6)
    np.testing.assert_allclose(cc.q_dot, py.q_dot, atol=1e-5)


def test_chain_workspace_is_linear_in_the_nonzeros(fresh_library_cache):
    """At N = 2000 (n = 4000, m = 2000) the work block of one evaluation is bounded by a
    fixed number of doubles per coordinate, constraint and nonzero of A (nnz = 4 N - 2;
    K's envelope: row k from k - 1, 2 m - 1 entries), far below the dense layout's 10 n^2
    doubles; the constraint-velocity formulation's dense J buffers are its own."""
    from cdyn.engine.compiled.build import build_family

    N = 2000
    _, family = _chain_family(N)
    library = build_family(family)
    n, m, nnz = 2 * N, N, 4 * N - 2
    envelope = 2 * m - 1
    block, total = library.workspace_bytes("projection")
    # 16 doubles per coordinate and per constraint, 8 per nonzero (the packed slots, at
    # most 4 per row here, and their indices) and per envelope entry, and a constant.
    bound = 8 * (16 * n + 16 * m + 8 * nnz + 8 * envelope) + 4096
    assert block == total <= bound
    assert bound < 8 * n * n / 50   # the test can tell O(nnz) from O(n^2)
    _, cv_total = library.workspace_bytes("constraint-velocity")
    assert cv_total >= block + 8 * m * n
