"""The exact invariant gradient of a templated family (the relative metrics' scales).

The scale of an invariant's drift is sum_j max |dI/dy_j| range(y_j) (run/relative_scales.py).
Forward differences of an O(N) sum cost 2n evaluations per sample: 37 s of a 45 s run of
the ring of 3000 beads, 400 s at 10 000. A family's invariant is a sum of one summand
template, so dI/dy is each summand's derivative by its members, added at their columns:
the family model (numpy) and the family library (``cdyn_invariant_gradient``) evaluate it.
The references are closed forms worked out by hand: the ring's angular momentum
L = sum_i x_i y_dot_i - y_i x_dot_i has dL/dx_i = y_dot_i, dL/dy_i = -x_dot_i,
dL/dx_dot_i = -y_i, dL/dy_dot_i = x_i; the chain's sum of squared x-offsets
S = sum_i (x_i - x_(i-1))^2 (x_0 = 0, the pivot) has dS/dx_k = 2 (x_k - x_(k-1)) -
2 (x_(k+1) - x_k) for k < N and 2 (x_N - x_(N-1)) at k = N.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.model.family_template import templated_family
from cdyn.engine.numeric.family_model import FamilyModel
from cdyn.engine.run.relative_scales import RelativeScales
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import SPECS

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")

RING = SPECS / "families" / "ring.yaml"
CHAIN_TEXT = (SPECS / "families" / "chain.yaml").read_text().replace(
    "initial:", 'invariants: {S: "sum((x[i] - x[i-1])**2 for i in 1..N)"}\ninitial:')


def _family(spec):
    template, why = templated_family(spec)
    assert template is not None, why
    return FamilyModel(spec, template)


def _ring_reference(q, q_dot):
    x, y, vx, vy = q[0::2], q[1::2], q_dot[0::2], q_dot[1::2]
    n = len(q)
    G = np.zeros((1, 2 * n))
    G[0, 0:n:2], G[0, 1:n:2] = vy, -vx
    G[0, n::2], G[0, n + 1::2] = -y, x
    return G


def _chain_reference(q):
    x = q[0::2]
    d = np.diff(x, prepend=0.0)  # x_k - x_(k-1), the pivot x_0 = 0
    grad_x = 2 * d - 2 * np.append(d[1:], 0.0)
    G = np.zeros((1, 4 * len(x)))
    G[0, 0:2 * len(x):2] = grad_x
    return G


def _state(n, seed):
    rng = np.random.default_rng(seed)
    return 0.7, rng.normal(size=n), rng.normal(size=n)


@pytest.mark.parametrize("N", [2, 7])
def test_family_model_gradient_is_the_closed_form(N):
    """The ring at N = 7, and at N = 2 (bead i + 1 is bead i - 1: members at one column
    add up), and the chain with its boundary x_0: the numpy gradient is the closed form."""
    ring = _family(load_spec(RING, overrides={"N": str(N)}))
    t, q, q_dot = _state(ring.n, N)
    np.testing.assert_allclose(ring.invariant_gradient(t, q, q_dot, ring.p),
                               _ring_reference(q, q_dot), rtol=1e-15, atol=1e-15)
    chain = _family(load_spec_text(CHAIN_TEXT, overrides={"N": str(N)}))
    t, q, q_dot = _state(chain.n, N + 1)
    np.testing.assert_allclose(chain.invariant_gradient(t, q, q_dot, chain.p),
                               _chain_reference(q), rtol=1e-14, atol=1e-14)


def test_a_sweep_task_s_model_keeps_the_family_s_exact_gradient():
    """A sweep's task sees the shared model through TaskModel; NumericModel's default
    invariant_gradient (None) once hid the family's there, so a Python-backend sweep of
    the ring took forward differences for its relative drift where a single run took
    the exact gradient (and their metrics differed)."""
    from cdyn.engine.batch.reuse import TaskModel

    spec = load_spec(RING, overrides={"N": "5"})
    task = TaskModel(_family(spec), spec, None)
    t, q, q_dot = _state(task.n, 3)
    np.testing.assert_allclose(task.invariant_gradient(t, q, q_dot, task.p),
                               _ring_reference(q, q_dot), rtol=1e-15, atol=1e-15)


@needs_cc
@pytest.mark.parametrize("N", [2, 7])
def test_family_library_gradient_is_the_closed_form(N, fresh_library_cache):
    """The same through the family's C library (the drivers' LibraryModel reads it)."""
    from cdyn.engine.compiled.build import build_family
    from cdyn.engine.compiled.library_model import LibraryModel

    for spec, reference in ((load_spec(RING, overrides={"N": str(N)}), "ring"),
                            (load_spec_text(CHAIN_TEXT, overrides={"N": str(N)}), "chain")):
        family = _family(spec)
        model = LibraryModel(family, build_family(family))
        t, q, q_dot = _state(family.n, N + 7)
        want = _ring_reference(q, q_dot) if reference == "ring" else _chain_reference(q)
        np.testing.assert_allclose(model.invariant_gradient(t, q, q_dot, family.p), want,
                                   rtol=1e-14, atol=1e-14)


def test_exact_gradient_gives_the_forward_differences_scale():
    """The scale of the ring's angular momentum (N = 40, 30 sampled states) from the exact
    gradient and from the forward differences agree to the differences' accuracy (their
    relative step is 1e-6: a few digits are all a scale needs)."""
    ring = _family(load_spec(RING, overrides={"N": "40"}))
    rng = np.random.default_rng(4)
    K = 30
    t = np.linspace(0, 1, K)
    q, q_dot = rng.normal(size=(K, ring.n)), rng.normal(size=(K, ring.n))

    def invariants(ts, qs, q_dots):
        return np.array([ring.invariants(ts[k], qs[k], q_dots[k], ring.p)
                         for k in range(len(ts))])

    def gradient(t_k, q_k, q_dot_k):
        return ring.invariant_gradient(t_k, q_k, q_dot_k, ring.p)

    exact, differences = RelativeScales(ring.n, 1, K), RelativeScales(ring.n, 1, K)
    rows = exact.rows(0, K)
    exact.update_invariants(t, q, q_dot, invariants, rows, gradient)
    differences.update_invariants(t, q, q_dot, invariants, rows)
    assert exact.invariant_scale(0) > 0
    assert exact.invariant_scale(0) == pytest.approx(differences.invariant_scale(0),
                                                     rel=1e-5)
