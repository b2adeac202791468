"""The template path of indexed families: each template derived once, one library for
every N, and the same M, Q, A, b, constraints and trajectories as the expanded path.

The reference of every comparison is the expanded path (the spec's N copies derived by
sympy, :class:`ConstrainedSystem`, evaluated by its lambdified functions), which the
template path never uses; both are evaluated at a random state, so agreement is to
rounding (1e-12 relative), not to a solver tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.model.family_template import templated_family
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.family_model import FamilyModel
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import SPECS

CHAIN = SPECS / "families" / "chain.yaml"
RING = SPECS / "families" / "ring.yaml"
#: Rounding-level agreement: the two paths compute the same expressions, cse'd apart.
RTOL = 1e-12
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")

#: The chain with its first link written as its own entry over 1..1 and the others over
#: 2..N, a linear spring force on x and an invariant sum: ranges, for clauses and sums.
CHAIN_RANGES = """
cdyn: 1
name: chain_ranges
parameters: {N: 4, g: 9.81, L: 1, c: 0.3}
indices: {i: 1..N}
coordinates: ["x[i], y[i]"]
boundary: {"x[0]": 0, "y[0]": 0}
forces: {"x[i]": "-c*x[i] + c*x[i-1]", "y[i]": -g}
constraints:
  holonomic:
    - "x[i]**2 + y[i]**2 - L**2 for i in 1..1"
    - "(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2 for i in 2..N"
invariants:
  height: sum(y[i] + i*x_dot[i] for i in 1..N)
initial:
  q: {"x[i]": "i*L*cos(pi/6)", "y[i]": "-i*L*sin(pi/6)"}
  q_dot: {"x[i]": 0, "y[i]": 0}
simulate: {t_end: 0.5, method: DOP853, rtol: 1e-9, atol: 1e-11}
output: {samples: 11}
"""


def _models(spec):
    template, why = templated_family(spec)
    assert template is not None, why
    return FamilyModel(spec, template), LambdifiedModel(ConstrainedSystem(spec))


def _close(a, b) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float).reshape(np.shape(a))
    scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
    assert np.max(np.abs(a - b), initial=0.0) <= RTOL * scale


def _cases():
    return [(CHAIN, 3), (CHAIN, 7), (RING, 3), (RING, 2), (RING, 6)]


def _spec(path, N):
    return load_spec(path, overrides={"N": str(N)})


def _random_state(model, seed=0):
    rng = np.random.default_rng(seed)
    return 0.37, rng.normal(size=model.n), rng.normal(size=model.n)


def _compare(evaluate, reference, model, expanded):
    t, q, q_dot = _random_state(model)
    for got, want in zip(evaluate(t, q, q_dot, model.p), reference(t, q, q_dot, expanded.p),
                         strict=True):
        _close(got, want)


@pytest.mark.parametrize(("path", "N"), _cases())
def test_numpy_templates_equal_the_expansion(path, N):
    """M, Q, A, b, phi, phi_q, [phi_dot], its Jacobian and the invariants of the numpy
    template model at a random state equal the expanded model's (ring N = 2: both
    neighbours are one bead, their Jacobian entries add up)."""
    family, expanded = _models(_spec(path, N))
    assert (family.n, family.m, family.h) == (expanded.n, expanded.m, expanded.h)
    assert family.parameter_names == expanded.parameter_names
    _compare(family.dynamics, expanded.dynamics, family, expanded)
    _compare(family.position_constraints, expanded.position_constraints, family, expanded)
    _compare(family.velocity_constraints, expanded.velocity_constraints, family, expanded)
    t, q, q_dot = _random_state(family)
    _close(family.invariants(t, q, q_dot, family.p), expanded.invariants(t, q, q_dot,
                                                                          expanded.p))


@needs_cc
@pytest.mark.parametrize(("path", "N"), [(CHAIN, 3), (CHAIN, 7), (RING, 2), (RING, 3)])
def test_compiled_templates_equal_the_expansion(path, N, fresh_library_cache):
    """The loop C library's terms (Q, A, b), constraints, Jacobians and invariants equal the
    expanded model's; its descriptor's nonzero pattern is the expanded A's."""
    from cdyn.engine.compiled.build import build_family

    family, expanded = _models(_spec(path, N))
    library = build_family(family)
    t, q, q_dot = _random_state(family)
    M, Q, A, b = library.terms(t, q, q_dot, family.p)
    _, Q_ref, A_ref, b_ref = expanded.dynamics(t, q, q_dot, expanded.p)
    for got, want in ((Q, Q_ref), (A, A_ref), (b, b_ref)):
        _close(got, want)
    _compare(library.position_constraints, expanded.position_constraints, family, expanded)
    _compare(library.velocity_constraints, expanded.velocity_constraints, family, expanded)
    phi, g, invariants = library.residuals([t], q[None], q_dot[None], family.p)
    phi_ref, _ = expanded.position_constraints(t, q, q_dot, expanded.p)
    g_ref, _ = expanded.velocity_constraints(t, q, q_dot, expanded.p)
    _close(phi[0], phi_ref)
    _close(g[0], g_ref)
    _close(invariants[0], expanded.invariants(t, q, q_dot, expanded.p))
    assert library.family_size == N


def test_ranges_for_clauses_and_sums_equal_the_expansion():
    """Rows over 1..1 and 2..N, a neighbour force, an invariant sum with the index as a
    number: equal to the expansion at N = 4."""
    for N in (4,):
        spec = load_spec_text(CHAIN_RANGES, overrides={"N": str(N)})
        family, expanded = _models(spec)
        _compare(family.dynamics, expanded.dynamics, family, expanded)
        _compare(family.velocity_constraints, expanded.velocity_constraints, family,
                 expanded)
        t, q, q_dot = _random_state(family)
        _close(family.invariants(t, q, q_dot, family.p),
               expanded.invariants(t, q, q_dot, expanded.p))


@needs_cc
def test_one_library_serves_every_N(fresh_library_cache):
    """N = 3 builds the library; N = 9 loads the same file (a cache hit), and the cache
    holds one model library."""
    from cdyn.engine.compiled.build import build_family

    first = build_family(_models(_spec(CHAIN, 3))[0])
    second = build_family(_models(_spec(CHAIN, 9))[0])
    assert first.path == second.path and second.cache_hit and not first.cache_hit
    assert (first.n, second.n) == (6, 18)
    assert len(list((fresh_library_cache / "models").glob("*.so"))) == 1


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=needs_cc)])
def test_trajectories_agree_with_the_expanded_path(backend, tmp_path):
    """The chain at N = 3 on the template path (the default) and on the expanded path
    (the model passed in): the same samples to within the run's tolerance."""
    from cdyn.engine.run.request import RunRequest
    from cdyn.engine.run.simulate import simulate

    spec = load_spec_text(CHAIN_RANGES, overrides={"N": "3"})
    request = RunRequest(backend=backend)
    templated = simulate(spec, request)
    expanded = simulate(spec, request, model=LambdifiedModel(ConstrainedSystem(spec)))
    assert templated.model.__class__.__name__ in ("FamilyModel", "LibraryModel")
    q1, q2 = np.asarray(templated.traj.q), np.asarray(expanded.traj.q)
    assert q1.shape == q2.shape
    # both runs hold rtol 1e-9 / atol 1e-11 per step over 0.5 s: 1e-6 is far above that
    # and far below the motion (the chain falls by ~0.5 L)
    assert np.max(np.abs(q1 - q2)) < 1e-6


@pytest.mark.parametrize(("text", "reason"), [
    ('mass: ["1 + i", "1 + i"]', "mass"),
    ("potential: sum(g*y[i] for i in 1..N)", "potential"),
])
def test_other_constructs_keep_the_expanded_path(text, reason):
    """A family with a mass or a potential is derived as expanded (the reason says why);
    a spec without indices is no family."""
    base = CHAIN_RANGES.replace("invariants:", f"{text}\ninvariants:")
    template, why = templated_family(load_spec_text(base))
    assert template is None and reason in why
    plain = load_spec(SPECS / "paper" / "ex01_nonautonomous_parabola.yaml")
    assert templated_family(plain) == (None, "not an indexed family")
