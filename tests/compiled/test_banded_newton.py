"""Radau's banded Newton solve (csrc/uk_banded.c) on the stiff spring chain.

Where a model's accelerations are banded (specs/families/spring_chain.yaml: no
constraints, identity mass, each mass pulled by its two links), the compiled Radau
solves each Newton system through its banded n x n Schur complement and computes the
finite-difference Jacobian in column groups. Checked here:
the banded LU against numpy's dense solve of the same matrix; the bandwidth the family
codegen derives against the dense finite-difference Jacobian's actual nonzeros; the
banded Jacobian against the dense one; and the banded and dense runs against an
independent reference (scipy's Radau at tight tolerance on the chain written out in
numpy below). Small specs keep the dense path (cdyn_radau_set_band_min's default).
"""

from __future__ import annotations

import contextlib
import ctypes

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cdyn.engine.api.running import run
from cdyn.engine.compiled.drivers import drivers
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.model.family_template import templated_family
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.family_model import FamilyModel
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.spec.document import load_spec
from tests.helpers import SPECS

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

SPRING_CHAIN = SPECS / "families" / "spring_chain.yaml"
#: The spec's parameters (specs/families/spring_chain.yaml).
G, L, K, C = 9.81, 1.0, 1e8, 1e6
#: Always the banded path / never it (cdyn_radau_set_band_min's threshold).
BAND_ALWAYS, DENSE_ONLY = 1, 10**9


@contextlib.contextmanager
def band_threshold(ny_min: int):
    lib = drivers().lib
    previous = lib.cdyn_radau_set_band_min(ny_min)
    try:
        yield lib
    finally:
        lib.cdyn_radau_set_band_min(previous)


def chain_rhs(t, y, N):
    """The spring chain's [q_dot; q_ddot], written out from its description: unit masses
    at p_k = (x_k, y_k), p_0 the pivot; link k from p_{k-1} to p_k has the tension
    K (l - L) + c dl/dt along it, pulling p_k towards p_{k-1} and p_{k-1} towards p_k."""
    q, v = y[:2 * N].reshape(N, 2), y[2 * N:].reshape(N, 2)
    p = np.vstack([np.zeros(2), q])
    w = np.vstack([np.zeros(2), v])
    d, dv = np.diff(p, axis=0), np.diff(w, axis=0)
    length = np.linalg.norm(d, axis=1)
    tension = K * (length - L) + C * np.sum(d * dv, axis=1) / length
    pull = (tension / length)[:, None] * d          # on mass k-1, minus on mass k
    a = -pull
    a[:-1] += pull[1:]
    a[:, 1] -= G
    return np.concatenate([v.ravel(), a.ravel()])


def chain_reference(N, t_eval):
    """scipy's Radau at rtol 1e-11 on chain_rhs, from the spec's initial state."""
    i = np.arange(1, N + 1)
    q0 = np.column_stack([i * L * np.cos(np.pi / 6), -i * L * np.sin(np.pi / 6)]).ravel()
    sol = solve_ivp(chain_rhs, (0.0, t_eval[-1]), np.concatenate([q0, np.zeros(2 * N)]),
                    method="Radau", t_eval=t_eval, rtol=1e-11, atol=1e-13, args=(N,))
    assert sol.success
    return sol.y.T


def _band_matrix(rng, d, ml, mu):
    A = rng.normal(size=(d, d)) * np.logspace(0, 3, d)[rng.permutation(d)][:, None]
    rows, cols = np.indices((d, d))
    A[(cols - rows > mu) | (rows - cols > ml)] = 0.0
    return A


def test_banded_lu_solves_pivoted_banded_systems():
    # rows scaled over three decades: the pivots move rows down by up to ml, filling the
    # ml diagonals above mu (a solve that dropped the fill or applied the swaps out of turn
    # is wrong by O(1))
    lib = drivers().lib
    rng = np.random.default_rng(5)
    for d, ml, mu in ((5, 1, 1), (12, 2, 1), (12, 1, 3), (40, 7, 6), (60, 3, 5)):
        A = _band_matrix(rng, d, ml, mu)
        b = rng.normal(size=d)
        x = np.ascontiguousarray(b.copy())
        A_c = np.ascontiguousarray(A)
        assert lib.cdyn_band_solve_test(d, ml, mu, A_c.ctypes.data, x.ctypes.data, 1) == 0
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)
    singular = np.zeros((4, 4))
    x = np.zeros(4)
    assert lib.cdyn_band_solve_test(4, 1, 1, singular.ctypes.data, x.ctypes.data, 0) == -1


def _family(N):
    spec = load_spec(SPRING_CHAIN, overrides={"N": str(N)})
    template, why = templated_family(spec)
    assert template is not None, why
    return spec, FamilyModel(spec, template), template


def test_spring_chain_templates_equal_the_expansion():
    """The template path reads the boundary at N + 1 (the free end's unused neighbour):
    its M, Q equal the expanded spec's at a random state."""
    spec, family, _ = _family(5)
    expanded = LambdifiedModel(ConstrainedSystem(spec))
    rng = np.random.default_rng(2)
    q, q_dot = rng.normal(size=10), rng.normal(size=10)
    _, Q, _, _ = family.dynamics(0.1, q, q_dot, family.p)
    _, Q_ref, _, _ = expanded.dynamics(0.1, q, q_dot, expanded.p)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(Q_ref)))


def test_bandwidth_and_banded_jacobian_of_the_spring_chain(fresh_library_cache):
    from cdyn.engine.compiled.build import build_family
    from cdyn.engine.compiled.family_codegen import FamilySource
    from cdyn.engine.compiled.library import FORMULATIONS
    from cdyn.engine.compiled.structs import RunState

    N = 6
    _, family, template = _family(N)
    # each mass's force names its two neighbours' x and y: |offset 2 + family - f| <= 3
    assert FamilySource(template).acc_band1() == 4
    for other in ("chain.yaml", "ring.yaml"):  # constrained / periodic: not banded
        other_spec = load_spec(SPECS / "families" / other)
        assert FamilySource(templated_family(other_spec)[0]).acc_band1() == 0
    library = build_family(family)
    rng = np.random.default_rng(7)
    i = np.arange(1, N + 1)
    q = np.column_stack([i * 0.9, -i * 0.5]).ravel() + 0.05 * rng.normal(size=2 * N)
    y = np.concatenate([q, rng.normal(size=2 * N)])
    dense = library.jacobian(0.0, y, family.p, analytic=False)
    # the dense Jacobian is [[0, I], [Jq, Jv]] with Jq, Jv in the band the descriptor
    # claims (b = 3)
    n = 2 * N
    np.testing.assert_array_equal(dense[:n], np.hstack([np.zeros((n, n)), np.eye(n)]))
    for block in (dense[n:, :n], dense[n:, n:]):
        rows, cols = np.nonzero(block)
        assert np.max(np.abs(cols - rows)) <= 3
        assert np.max(np.abs(cols - rows)) == 3  # and no narrower (x_i's force on y_i+1)
    J = np.zeros_like(dense)
    err = np.zeros(len(y))
    run_state = RunState(formulation=FORMULATIONS["standard"])
    p = np.ascontiguousarray(family.p, dtype=float)
    with band_threshold(BAND_ALWAYS) as lib:
        st = lib.cdyn_band_jacobian_test(library.md, ctypes.byref(run_state), p.ctypes.data,
                                         0.0, y.ctypes.data, J.ctypes.data, err.ctypes.data)
    assert st == 0
    # the same increments and the same rows of the same evaluations: equal entries
    np.testing.assert_array_equal(J, dense)
    assert run_state.nfev == 1 + 14  # f(t, y), then 2b + 1 = 7 column groups of q, of q_dot


@pytest.mark.parametrize(("threshold", "banded"), [(BAND_ALWAYS, True), (DENSE_ONLY, False)])
def test_banded_and_dense_radau_match_the_reference(threshold, banded):
    N, t_end = 4, 0.3
    with band_threshold(threshold):
        result = run(SPRING_CHAIN, overrides={"N": N}, backend="compiled", method="Radau",
                     t_end=t_end, rtol=1e-8, atol=1e-10)
    assert result.status == "ok"
    ref = chain_reference(N, np.asarray(result.t))
    newton = result.solver["newton_solve"]
    assert newton.endswith("(lower 3, upper 3)") if banded else newton == "dense LU"
    y = np.hstack([result.q, result.q_dot])
    scale = 1.0 + np.abs(ref)
    # velocities too: the stiff links' decay is in them
    assert np.max(np.abs(y - ref) / scale) < 1e-6


def test_large_chains_take_the_banded_path_by_default():
    result = run(SPRING_CHAIN, overrides={"N": 20}, backend="compiled", t_end=0.01)
    assert result.status == "ok"
    assert result.solver["newton_solve"].startswith("banded LU")
    small = run(SPRING_CHAIN, overrides={"N": 3}, backend="compiled", t_end=0.01)
    assert small.solver["newton_solve"] == "dense LU"
