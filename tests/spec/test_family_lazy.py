"""Reading a large templated family without writing it out (engine/spec/family_lazy.py).

The reference of every comparison is the ordinary read (``build_spec(...,
templated=False)``: the family written out into N copies and each parsed), which stays
available; the lazy read must give the same Spec field by field, the same model (M, Q,
A, b evaluated at a random state by the expanded path's lambdified functions) and the
same problems.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cdyn.engine.errors import SpecError
from cdyn.engine.model.family_template import templated_family
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.numeric.family_model import FamilyModel
from cdyn.engine.numeric.initial import consistent_initial_state
from cdyn.engine.numeric.lambdified import LambdifiedModel
from cdyn.engine.spec.document import build_spec, load_spec, load_spec_text
from cdyn.engine.spec.family_lazy import ORDINARY_MAX_N, Deferred
from cdyn.engine.spec.yaml_source import parse_spec_text
from tests.helpers import SPECS

CHAIN = SPECS / "families" / "chain.yaml"
#: Periodic, indexed parameters theta[i] and rate[i] (rate naming theta), a definition
#: r2[i] used by the constraint, and an invariant summed over the index.
RING = SPECS / "families" / "ring.yaml"
#: The chain with a force on x reaching two links back (x[i-2], whose boundary values the
#: probe must see), its first link a row of its own over 1..1 and the rest
#: over 2..N, and initial values that use the index and N.
WIDE = """
cdyn: 1
name: wide
parameters: {N: 4, g: 9.81, L: 1, c: 0.3}
indices: {i: 1..N}
coordinates: ["x[i], y[i]"]
boundary: {"x[0]": 0, "x[-1]": "L"}
forces: {"x[i]": "-c*x[i] + c*x[i-2] - x[i-1]", "y[i]": -g}
constraints:
  holonomic:
    - "x[i]**2 + y[i]**2 - L**2 for i in 1..1"
    - "(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2 for i in 2..N"
initial:
  q: {"x[i]": "i*L*cos(pi/6) + i/N", "y[i]": "-i*L*sin(pi/6)"}
  q_dot: {"x_dot[i]": "sqrt(i)/10", "y[i]": 0}
simulate: {t_end: 0.5, method: DOP853, rtol: 1e-9, atol: 1e-11}
output: {samples: 11}
"""
#: Rounding-level agreement: the two models compute the same expressions, cse'd apart.
RTOL = 1e-12


def _ordinary(text: str, N: int, source: str = "<spec>", name: str = "spec"):
    _, root = parse_spec_text(text, source)
    return build_spec(root, text, source, name, {"N": str(N)}, templated=False)


def _same_fields(lazy, ordinary) -> None:
    """Every field of the lazy Spec equals the ordinary read's (the deferred ones read)."""
    for f in dataclasses.fields(ordinary):
        got, want = getattr(lazy, f.name), getattr(ordinary, f.name)
        if f.name == "initial":
            assert list(got.q.items()) == list(want.q.items())
            assert list(got.q_dot.items()) == list(want.q_dot.items())
            assert (got.guess, got.consistency, got.tolerance) == \
                (want.guess, want.consistency, want.tolerance)
        elif f.name == "lines":  # also in the same order
            assert list(got.items()) == list(want.items())
        else:
            assert got == want, f.name


@pytest.mark.parametrize("N", [ORDINARY_MAX_N + 1, 97])
def test_the_chain_read_lazily_is_the_ordinary_read(N):
    """Coordinates, parameter values, lines, initial values (exact), and the deferred
    forces and constraints are the ordinary read's; the template path reads none of the
    deferred fields."""
    lazy = load_spec(CHAIN, overrides={"N": str(N)})
    assert isinstance(lazy.holonomic, Deferred) and len(lazy.holonomic) == N
    template, why = templated_family(lazy)
    assert template is not None, why
    consistent_initial_state(FamilyModel(lazy, template))  # reads the rows' names
    assert lazy.holonomic._value is None and lazy.forces._value is None
    _same_fields(lazy, _ordinary(CHAIN.read_text(), N, str(CHAIN), "chain"))


@pytest.mark.parametrize("N", [25, 40])
def test_the_ring_read_lazily_is_the_ordinary_read(N):
    """The ring's indexed parameters (theta1 .. thetaN, rate1 .. rateN: exact values,
    at N = 40 closed forms of sin(pi*k/20)), its definitions and its invariant are the
    ordinary read's, and so is every other field; the template path and the consistent
    start read none of the deferred fields."""
    lazy = load_spec(RING, overrides={"N": str(N)})
    assert isinstance(lazy.invariants, Deferred) and len(lazy.invariants) == 1
    assert isinstance(lazy.definitions, Deferred) and len(lazy.definitions) == N
    assert len(lazy.parameters) == len(lazy.parameter_values) == 5 + 2 * N
    template, why = templated_family(lazy)
    assert template is not None, why
    consistent_initial_state(FamilyModel(lazy, template))
    for name in ("forces", "holonomic", "definitions", "invariants"):
        assert getattr(lazy, name)._value is None, name
    _same_fields(lazy, _ordinary(RING.read_text(), N, str(RING), "ring"))


def test_the_lazy_ring_gives_the_expanded_model_and_invariant():
    """At a random state the ring's template model (from the lazy read) gives the
    expanded model's M, Q, A and b, and its invariant is sum_i x_i y_dot_i - y_i x_dot_i
    (computed here from the state)."""
    N = 25
    lazy = load_spec(RING, overrides={"N": str(N)})
    family = FamilyModel(lazy, templated_family(lazy)[0])
    expanded = LambdifiedModel(ConstrainedSystem(_ordinary(RING.read_text(), N)))
    np.testing.assert_array_equal(family.p, expanded.p)
    rng = np.random.default_rng(5)
    t, q, q_dot = 0.2, rng.normal(size=family.n), rng.normal(size=family.n)
    want = expanded.dynamics(t, q, q_dot, expanded.p)
    for got, ref in zip(family.dynamics(t, q, q_dot, family.p), want, strict=True):
        got, ref = np.asarray(got, float), np.asarray(ref, float).reshape(np.shape(got))
        assert np.max(np.abs(got - ref)) <= RTOL * max(1.0, np.max(np.abs(ref)))
    x, y, x_dot, y_dot = q[0::2], q[1::2], q_dot[0::2], q_dot[1::2]
    (momentum,) = np.ravel(family.invariants(t, q, q_dot, family.p))
    assert momentum == pytest.approx(np.sum(x * y_dot - y * x_dot), rel=RTOL, abs=RTOL)


def test_the_ring_past_the_ordinary_read_s_limits_is_read_lazily():
    """At N = 300 the ordinary read refuses the ring's invariant (its sum written out
    passes the expression limits); the lazy read does not write it out, so the spec
    reads, and the template path takes it, while reading the expanded invariant gives
    the ordinary read's refusal."""
    with pytest.raises(SpecError) as ordinary:
        _ordinary(RING.read_text(), 300, str(RING), "ring")
    assert "invariants.angular_momentum" in str(ordinary.value)
    lazy = load_spec(RING, overrides={"N": "300"})
    assert templated_family(lazy)[0] is not None
    with pytest.raises(SpecError) as deferred:
        dict(lazy.invariants)
    assert str(deferred.value) == str(ordinary.value)


@pytest.mark.parametrize(("old", "new", "words"), [
    ("theta[i]: 2*pi*i/N", "theta[i]: 2*pi*i/NN", "did you mean 'N'?"),
    ("rate[i]: w + a*sin(theta[i])", "rate[i]: w + a*sin(thetaa[i])", "thetaa"),
    ("r2[i]: x[i]**2 + y[i]**2", "r2[i]: x[i]**2 + yy[i]**2", "'yy' is not an indexed"),
    ("x[i]*y_dot[i] - y[i]*x_dot[i]", "x[i]*y_dot[i] - y[i]*z_dot[i]", "z_dot"),
    ('"R*cos(theta[i])"', '"R*cos(tehta[i])"', "tehta"),
])
def test_bad_ring_entries_give_the_ordinary_read_s_problems(old, new, words):
    """A mistake in an indexed parameter, a definition, the invariant's sum or an
    initial value at N = 60 is reported as the ordinary read reports it."""
    text = RING.read_text()
    assert old in text
    text = text.replace(old, new)
    with pytest.raises(SpecError) as lazy:
        load_spec_text(text, overrides={"N": "60"})
    with pytest.raises(SpecError) as ordinary:
        _ordinary(text, 60)
    assert str(lazy.value) == str(ordinary.value)
    assert words in str(lazy.value)


def test_wide_offsets_ranges_and_index_values_are_read_as_the_expansion():
    """Offsets i-2 and i-1, rows over 1..1 and 2..N, boundary values at 0 and -1, a
    velocity key x_dot[i] and initial values of i and N: the same Spec at N = 80."""
    lazy = load_spec_text(WIDE, overrides={"N": "80"})
    assert isinstance(lazy.forces, Deferred)
    _same_fields(lazy, _ordinary(WIDE, 80))


def test_two_items_of_one_entry_and_two_entries_on_one_line_are_named_apart():
    """Rows that share a name (the items of one entry; two entries on one line) get the
    ordinary read's "(item k)" names, and the counts add up."""
    text = CHAIN.read_text().replace(
        'holonomic: ["(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2"]',
        'holonomic: ["(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2, x[i] - y[i]", '
        '"x[i] + y[i] - 1 for i in 2..3"]')
    lazy = load_spec_text(text, overrides={"N": "40"})
    assert isinstance(lazy.holonomic, Deferred) and len(lazy.holonomic) == 2 * 40 + 2
    assert "(item" in lazy.holonomic_names[0]
    _same_fields(lazy, _ordinary(text, 40))


def test_the_lazy_spec_gives_the_expanded_model():
    """The template model of the lazy spec and the expanded model of the ordinary read
    give the same M, Q, A and b at a random state (and the expanded path run on the lazy
    spec itself, through its deferred fields, gives them too)."""
    N = ORDINARY_MAX_N + 4
    lazy = load_spec_text(WIDE, overrides={"N": str(N)})
    family = FamilyModel(lazy, templated_family(lazy)[0])
    expanded = LambdifiedModel(ConstrainedSystem(_ordinary(WIDE, N)))
    through_lazy = LambdifiedModel(ConstrainedSystem(lazy))
    rng = np.random.default_rng(3)
    t, q, q_dot = 0.37, rng.normal(size=family.n), rng.normal(size=family.n)
    want = expanded.dynamics(t, q, q_dot, expanded.p)
    for model in (family, through_lazy):
        for got, ref in zip(model.dynamics(t, q, q_dot, model.p), want, strict=True):
            got, ref = np.asarray(got, float), np.asarray(ref, float).reshape(np.shape(got))
            assert np.max(np.abs(got - ref)) <= RTOL * max(1.0, np.max(np.abs(ref)))


@pytest.mark.parametrize(("entry", "words"), [
    ('"(x[i] - x[i-1])**2 + (yy[i] - y[i-1])**2 - L**2"', "'yy' is not an indexed family"),
    ('"(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - LL**2"', "did you mean 'L'?"),
    ('"(x[i] - x[i-1])**2 + (y[i] - y[i+1])**2 - L**2"', "outside the range of y"),
])
def test_bad_entries_give_the_ordinary_read_s_problems(entry, words):
    """A mistake in a template at N = 60 is reported as the ordinary read reports it
    (field with its index values, YAML line, did-you-mean, how many entries share it)."""
    text = CHAIN.read_text().replace(
        '"(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2"', entry)
    with pytest.raises(SpecError) as lazy:
        load_spec_text(text, overrides={"N": "60"})
    with pytest.raises(SpecError) as ordinary:
        _ordinary(text, 60)
    assert str(lazy.value) == str(ordinary.value)
    assert words in str(lazy.value)


def test_shapes_off_the_template_path_keep_the_ordinary_read():
    """A --set of an expanded parameter (theta3), an invariant that is no sum over the
    index, a plain parameter after an indexed one, a small N and a parameter that spells
    a member name (x12 of x[i], which clashes only from N = 12 on) are read the ordinary
    way."""
    ring = RING.read_text()
    for text, overrides in (
            (ring, {"N": "60", "theta3": "1"}),
            (ring.replace("sum(x[i]*y_dot[i] - y[i]*x_dot[i] for i in 1..N)",
                          "x[1]*y_dot[1] - y[1]*x_dot[1]"), {"N": "60"}),
            (ring.replace("indices:", "  c: 2\nindices:"), {"N": "60"})):
        spec = load_spec_text(text, overrides=overrides)
        assert isinstance(spec.holonomic, tuple)
    assert load_spec_text(ring, overrides={"N": "60", "theta3": "1"}
                          ).parameter_values["theta3"] == 1
    small = load_spec(CHAIN, overrides={"N": str(ORDINARY_MAX_N)})
    assert isinstance(small.holonomic, tuple)
    clash = CHAIN.read_text().replace("parameters: {N: 3,", "parameters: {x12: 1, N: 3,")
    with pytest.raises(SpecError) as problem:
        load_spec_text(clash, overrides={"N": "60"})
    assert "x12" in str(problem.value)


@pytest.mark.parametrize("backend", ["python", "compiled"])
@pytest.mark.parametrize("path", [CHAIN, RING], ids=["chain", "ring"])
def test_a_run_of_the_lazy_spec_is_the_run_of_the_ordinary_read(backend, path, monkeypatch,
                                                                tmp_path):
    """The chain and the ring at N = 24 run from the lazy read and from the ordinary read
    (the lazy read switched off), each cold in a cache of its own (no warm run answers
    the second from the first): the same trajectory (and the ring's invariant) bit for
    bit."""
    import cdyn
    from cdyn.engine.compiled import library
    from cdyn.engine.compiled.toolchain import compiler
    from cdyn.engine.spec import family_lazy

    if backend == "compiled" and compiler() is None:
        pytest.skip("no C compiler")
    N = ORDINARY_MAX_N + 4
    runs = []
    for limit, lazy_read in ((ORDINARY_MAX_N, True), (10**9, False)):
        monkeypatch.setattr(family_lazy, "ORDINARY_MAX_N", limit)
        monkeypatch.setenv("CDYN_CACHE_DIR", str(tmp_path / f"cache{limit}"))
        library._LOADED.clear()
        spec = load_spec(path, overrides={"N": str(N)})
        assert isinstance(spec.holonomic, Deferred) == lazy_read
        runs.append(cdyn.run(path, overrides={"N": N}, t_end=0.1, backend=backend))
        assert runs[-1].solver["warm"] == "cold"
    lazy, ordinary = runs
    assert lazy.status == ordinary.status == "ok"
    np.testing.assert_array_equal(lazy.q, ordinary.q)
    np.testing.assert_array_equal(lazy.q_dot, ordinary.q_dot)
    for name in ordinary.invariants:
        np.testing.assert_array_equal(lazy.invariants[name], ordinary.invariants[name])


def test_the_lazy_spec_pickles_as_the_ordinary_read_does():
    """A sweep sends its Spec to worker processes: the lazy one pickles, and the copy's
    deferred fields read the same expansion."""
    import pickle

    for path in (CHAIN, RING):
        lazy = load_spec(path, overrides={"N": "30"})
        copy = pickle.loads(pickle.dumps(lazy))
        assert isinstance(copy.holonomic, Deferred)
        _same_fields(copy, _ordinary(path.read_text(), 30, str(path), path.stem))


@pytest.mark.parametrize(("old", "new"), [
    ("theta[i]: 2*pi*i/N", "theta[i]: 2*pi/(i - 30)"),
    ('"R*cos(theta[i])"', '"R*cos(theta[i]) + 1/(N - 2*i)"'),
    ('"R*cos(theta[i])"', '"R*cos(theta[i]) + 10**306*i**2"'),
])
def test_values_bad_at_an_index_the_probe_does_not_read_are_reported(old, new):
    """A value that is infinite or beyond a double at one index only (i = 30 of N = 60,
    past the probe's N) is read the ordinary way, which reports that index."""
    text = RING.read_text().replace(old, new)
    with pytest.raises(SpecError) as lazy:
        load_spec_text(text, overrides={"N": "60"})
    with pytest.raises(SpecError) as ordinary:
        _ordinary(text, 60)
    assert str(lazy.value) == str(ordinary.value)
    assert "30" in str(lazy.value) or "double" in str(lazy.value)


def _trig_cases(N: int, ks) -> list:
    """(shortcut, constructor) of sin and cos of 2*pi*k/N for each k: built by
    :func:`trig_at` from the template's atom, and by sympy's constructor."""
    import sympy as sp

    from cdyn.engine.spec.family_lazy_trig import trig_at

    i = sp.Symbol("i", integer=True)
    out = []
    for f in (sp.sin, sp.cos):
        atom = f(2 * sp.pi * i / N)
        for k in ks:
            argument = atom.args[0].xreplace({i: sp.Integer(k)})
            out.append((trig_at(atom, argument), f(argument)))
    return out


@pytest.mark.parametrize("N", [10000, 9999, 7919, 4096, 2520, 360, 50, 26])
def test_sin_and_cos_of_pi_multiples_are_sympy_s(N):
    """The shortcut past sympy's closed-form search gives the constructor's expression
    (the same tree, so the same float) for k of every sign and size, including
    denominators with closed forms (taken by the constructor) and without."""
    ks = np.random.default_rng(N).integers(-N - 3, 3 * N, size=60)
    for got, want in _trig_cases(N, [int(k) for k in ks] + [1, N // 4, N // 2, N]):
        assert got == want and str(got) == str(want)
        if want != 0:
            assert float(got) == float(want)


def test_the_shortcut_is_off_on_any_other_sympy(monkeypatch):
    """The shortcut repeats the steps of one sympy version's sin.eval and cos.eval; on
    any other version (the suite runs on whatever sympy >= 1.12 is installed) it must
    leave every argument to the constructor, so the values stay sympy's (the ring's
    setup at N = 10,000 then costs 27 s instead of 5). To take it on a new version,
    check those steps against its source and the tests above, then update
    SYMPY_VERSION."""
    import sympy as sp

    from cdyn.engine.spec import family_lazy_trig

    def taken(_c):
        raise AssertionError("the shortcut was taken on another sympy version")

    monkeypatch.setattr(family_lazy_trig, "SYMPY_VERSION", "0.0.0")
    monkeypatch.setattr(family_lazy_trig, "_sin", taken)
    monkeypatch.setattr(family_lazy_trig, "_cos", taken)
    for got, want in _trig_cases(10000, [1, 7, 1234, 9999]):
        assert got == want and str(got) == str(want)
    assert family_lazy_trig.trig_at(sp.sin(sp.Symbol("x")), sp.pi / 7777) == \
        sp.sin(sp.pi / 7777)


@pytest.mark.slow
def test_sin_and_cos_of_the_ring_at_N_10000_are_sympy_s_at_every_index():
    """Every index of the ring at N = 10,000 (what its values are built from): the
    shortcut's sin and cos are the constructor's (about a minute of sympy)."""
    for got, want in _trig_cases(10000, range(1, 10001)):
        assert got == want and str(got) == str(want)
