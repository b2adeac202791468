"""Indexed families (`indices`, `boundary`, ``x[i]`` templates): what they expand into.

Every expectation is written out by hand (or built with sympy in the test) for the same
system without families; a template is right when its expansion is that spec's Spec and
model, term for term. Bad input is refused with the expanded entry's name and the
template's line.
"""

from __future__ import annotations

import math

import pytest
import sympy as sp

from cdyn.engine.errors import SpecError
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import load_spec, load_spec_text
from cdyn.engine.spec.families import MAX_EXPANDED_ENTRIES, MAX_FAMILY_SIZE
from tests.benchmarks.chain import chain_spec
from tests.helpers import SPECS, cdyn_process, write_spec

CHAIN = SPECS / "families" / "chain.yaml"
RING = SPECS / "families" / "ring.yaml"


def problems(text: str, overrides: dict | None = None) -> list:
    with pytest.raises(SpecError) as info:
        load_spec_text(text, overrides=overrides)
    return info.value.problems


def same(a, b) -> bool:
    """Two sympy matrices (or expressions) equal term for term."""
    return sp.simplify(sp.Matrix([a]) - sp.Matrix([b])) == sp.zeros(*sp.Matrix([a]).shape)


def hand_ring(N: int) -> str:
    """The ring written without families: every name, every neighbour, wrapped by hand."""
    def nb(i, d):
        return (i - 1 + d) % N + 1
    coords = ", ".join(f"x{i}, y{i}" for i in range(1, N + 1))
    forces = ", ".join(
        f'x{i}: "k*(x{nb(i, 1)} - 2*x{i} + x{nb(i, -1)})", '
        f'y{i}: "k*(y{nb(i, 1)} - 2*y{i} + y{nb(i, -1)})"' for i in range(1, N + 1))
    holo = ", ".join(f'"x{i}**2 + y{i}**2 - R**2"' for i in range(1, N + 1))
    L = " + ".join(f"x{i}*y{i}_dot - y{i}*x{i}_dot" for i in range(1, N + 1))
    ang = {i: f"2*pi*{i}/{N}" for i in range(1, N + 1)}
    q = ", ".join(f'x{i}: "R*cos({ang[i]})", y{i}: "R*sin({ang[i]})"' for i in ang)
    qd = ", ".join(f'x{i}: "-(w + a*sin({ang[i]}))*R*sin({ang[i]})", '
                   f'y{i}: "(w + a*sin({ang[i]}))*R*cos({ang[i]})"' for i in ang)
    return (f"parameters: {{N: {N}, k: 1, R: 1, w: 0.5, a: 0.1}}\ncoordinates: [{coords}]\n"
            f"forces: {{{forces}}}\nconstraints: {{holonomic: [{holo}]}}\n"
            f'invariants: {{angular_momentum: "{L}"}}\n'
            f"initial: {{q: {{{q}}}, q_dot: {{{qd}}}}}\n")


# --- the shipped specs against their hand-written equivalents -------------------------------
@pytest.mark.parametrize("N", [1, 3])
def test_chain_spec_is_the_generated_chain(N):
    """specs/families/chain.yaml with --set N equals tests/benchmarks/chain.py's YAML
    (written entry by entry by a script): same names, M, Q, phi and initial state."""
    fam = load_spec(CHAIN, {"N": str(N)})
    ref = load_spec_text(chain_spec(N))
    assert fam.coordinates == ref.coordinates == tuple(
        c for k in range(1, N + 1) for c in (f"x{k}", f"y{k}"))
    a, b = ConstrainedSystem(fam), ConstrainedSystem(ref)
    subs_a, subs_b = fam.parameter_substitution(), ref.parameter_substitution()
    assert a.M == b.M == sp.eye(2 * N)
    assert same(a.Q.xreplace(subs_a), b.Q.xreplace(subs_b))
    assert same(a.phi.xreplace(subs_a), b.phi.xreplace(subs_b))
    assert same(a.A.xreplace(subs_a), b.A.xreplace(subs_b))
    for name in fam.coordinates:
        assert float(fam.initial.q[name]) == pytest.approx(float(ref.initial.q[name]),
                                                           abs=1e-15)
        assert fam.initial.q_dot[name + "_dot"] == 0


@pytest.mark.parametrize("N", [3, 5])
def test_ring_spec_is_the_hand_written_ring(N):
    """The periodic index wraps x[N+1] to x1 and x[0] to xN, as written by hand."""
    fam, ref = load_spec(RING, {"N": str(N)}), load_spec_text(hand_ring(N))
    assert fam.coordinates == ref.coordinates
    subs = fam.parameter_substitution()
    assert same(fam.forces.xreplace(subs), ref.forces.xreplace(ref.parameter_substitution()))
    assert same(list(fam.holonomic), list(ref.holonomic))
    assert same(fam.invariants["angular_momentum"], ref.invariants["angular_momentum"])
    for group in ("q", "q_dot"):
        got, want = getattr(fam.initial, group), getattr(ref.initial, group)
        assert set(got) == set(want)
        for name in want:
            assert float(got[name].xreplace(subs)) == pytest.approx(
                float(want[name].xreplace(ref.parameter_substitution())), abs=1e-15)


def test_ring_velocity_family_and_parameter_family_members():
    """x_dot[i] is the velocity of x[i]; a parameter family's members take --set."""
    spec = load_spec(RING, {"N": "4", "theta2": "1"})
    assert "theta2" in spec.parameters and spec.parameter_values["theta2"] == 1
    x2, y2 = sp.symbols("x2 y2", real=True)
    assert float(spec.initial.q["x2"]) == pytest.approx(math.cos(1), abs=1e-15)
    assert float(spec.initial.q["y2"]) == pytest.approx(math.sin(1), abs=1e-15)
    L = spec.invariants["angular_momentum"]
    assert sp.Symbol("y3_dot", real=True) in L.free_symbols and len(L.args) == 8


def test_set_N_changes_the_size_and_N_200_is_read():
    spec = load_spec(CHAIN, {"N": "200"})
    assert spec.n == 400 and len(spec.holonomic) == 200
    x199, x200, y199, y200, L = sp.symbols("x199 x200 y199 y200 L", real=True)
    assert sp.expand(spec.holonomic[-1] - ((x200 - x199)**2 + (y200 - y199)**2 - L**2)) == 0
    assert load_spec(CHAIN, {"N": "4.0"}).n == 8  # a sweep's grid value 4.0 is the integer 4


# --- the template language ------------------------------------------------------------------
def test_sums_nested_ranges_and_index_values():
    """sum() over a range, a triangular double sum, an entry's own for clause, an index
    used as a number, and a definition family, against sympy's own sums."""
    spec = load_spec_text("""
        parameters: {N: 4}
        indices: {i: 1..N}
        coordinates: ["q[i]"]
        definitions: {"s[i]": "i*q[i]"}
        potential: >-
          sum(q[i]**2/2 for i in 1..N) + sum(sum(q[i]*q[j] for j in i+1..N) for i in 1..N)
        forces: {"q[i] for i in 2..3": "s[i] + i**2"}
        invariants: {W: "sum(s[i] for i in 1..N)"}
    """.replace("\n        ", "\n"))
    q = sp.symbols("q1:5", real=True)
    V = sum(x**2 / 2 for x in q) + sum(q[i] * q[j] for i in range(4) for j in range(i + 1, 4))
    assert sp.expand(spec.potential - V) == 0
    assert list(spec.forces) == [0, 2 * q[1] + 4, 3 * q[2] + 9, 0]
    assert sp.expand(spec.invariants["W"] - sum((k + 1) * q[k] for k in range(4))) == 0


def test_lattice_with_boundary_rows():
    """A 2-D family z[i, j] with boundary rows given by a pattern z[0, j] = f(j)."""
    spec = load_spec_text("""
        parameters: {N: 3, k: 2}
        indices: {i: 1..N, j: 1..2}
        coordinates: ["z[i, j]"]
        boundary: {"z[0, j]": "j/10", "z[N+1, j]": 0}
        forces: {"z[i, j]": "k*(z[i+1, j] - 2*z[i, j] + z[i-1, j])"}
    """.replace("\n        ", "\n"))
    assert spec.coordinates == ("z1_1", "z1_2", "z2_1", "z2_2", "z3_1", "z3_2")
    z = {(i, j): sp.Symbol(f"z{i}_{j}", real=True) for i in (1, 2, 3) for j in (1, 2)}
    zz = {**z, **{(0, j): sp.Rational(j, 10) for j in (1, 2)}, **{(4, j): 0 for j in (1, 2)}}
    want = [2 * (zz[i + 1, j] - 2 * zz[i, j] + zz[i - 1, j]) for i in (1, 2, 3) for j in (1, 2)]
    subs = spec.parameter_substitution()
    assert [sp.expand(f.xreplace(subs)) for f in spec.forces] == [sp.expand(w) for w in want]


def test_specs_without_families_are_read_as_before():
    text = "coordinates: [x]\nforces: [-x]\ndescription: 'a range 1..2 in prose'\n"
    assert load_spec_text(text).forces[0] == -sp.Symbol("x", real=True)


# --- bad input: the expanded entry's name and the template's line ----------------------------
CHAIN_BAD = """parameters: {N: 9, L: 1}
indices: {i: 1..N}
coordinates: ["x[i], y[i]"]
constraints:
  holonomic:
    - "x[1]**2 + y[1]**2 - L**2"
    - "(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2 for i in 2..N"
    - "x[i] - y_dot[i] for i in 7..7"
"""


def test_problem_names_the_expanded_entry_at_the_template_line():
    found = problems(CHAIN_BAD)
    assert [(p.field, p.line) for p in found] == [("constraints.holonomic[i=7]", 8)]
    assert "velocities (y7_dot)" in found[0].message


def _chain_with(entry: str) -> str:
    return CHAIN_BAD.replace('"(x[i] - x[i-1])**2 + (y[i] - y[i-1])**2 - L**2 for i in 2..N"',
                             entry).replace('"x[i] - y_dot[i] for i in 7..7"', '"x[1]"')


@pytest.mark.parametrize("entry, field, words", [
    ('"(x[i] - x[i-1])**2 - L**2"', "constraints.holonomic[i=1]",
     "x[0] is outside the range of x (1..9)"),
    ('"(x[i] - x[i-1])**2 - L**2 for i in 2..N+1"', "constraints.holonomic[i=10]",
     "x[10] is outside the range of x"),
    ('"(x[k] - x[k-1])**2 - L**2"', "constraints.holonomic[1]", "unknown index 'k'"),
])
def test_out_of_range_and_unknown_indices(entry, field, words):
    found = problems(_chain_with(entry))
    assert [(p.field, p.line) for p in found] == [(field, 7)], found
    assert words in found[0].message


@pytest.mark.parametrize("value, words", [
    ("2.5", "must be an integer to be used as an index bound or subscript, got 5/2 "
            "(--set N=2.5)"),
    (str(MAX_FAMILY_SIZE + 1), f"at most {MAX_FAMILY_SIZE}"),
    ("nonsense", "has no valid value"),
])
def test_bad_N_is_refused_at_the_indices_line(value, words):
    found = problems(CHAIN_BAD, {"N": value})
    assert (found[0].field, found[0].line) == ("indices.i", 2), found
    assert words in found[0].message


@pytest.mark.parametrize("text, field, words", [
    ("indices: {i: 1..N}\ncoordinates: ['x[i]']\nparameters: {N: 2}\nforces: {'z[i]': 1}",
     "forces.z[i]", "'z' is not an indexed family"),
    ("indices: {i: {range: 1..3, periodic: maybe}}\ncoordinates: ['x[i]']",
     "indices.i.periodic", "true or false"),
    ("indices: {i: 1..3}\ncoordinates: ['x[i]']\nboundary: {'x[2]': 0}",
     "boundary.x[2]", "inside the range"),
    ("indices: {i: 1..3}\ncoordinates: ['x[i]']\npotential: 'x[i]**2'",
     "potential", "index 'i' is not bound"),
    ("indices: {i: 1..3}\ncoordinates: ['x[i]']\npotential: 'sum(x[i] for i in 1|3)'",
     "potential", "'|' is not allowed"),
    ("indices: {i: 1..3}\ncoordinates: ['x[i]']\nforces: {'2*x[i]': 1}",
     "forces.2*x[i]", "a key is one family member"),
    ("indices: {i: 1..3}\ncoordinates: ['x[i]']\nforces: ['x[i/2]']",
     "forces[i=1]", "use // for integer division"),
    ("indices: {i: 1..3}\ncoordinates: ['x[i] for i in 1..3 if i']",
     "coordinates[0]", "expected 'for NAME in A..B'"),
    ("indices: {t: 1..3}\ncoordinates: ['x[t]']", "indices.t", "reserved"),
    ("indices: {i: 1..400, j: 1..400}\ncoordinates: ['z[i, j]']",
     "coordinates[0]", f"more than {MAX_EXPANDED_ENTRIES} entries"),
])
def test_bad_templates(text, field, words):
    found = problems(text)
    assert any(p.field.startswith(field.split("[")[0]) and words in p.message and p.line is not None
               for p in found), found


def test_one_mistake_in_200_entries_is_reported_once():
    found = problems(CHAIN_BAD.replace('"x[i] - y_dot[i] for i in 7..7"', '"x[i] - g"'),
                     {"N": "200"})
    assert len(found) == 1 and found[0].field == "constraints.holonomic[i=1]"
    assert found[0].message == "undeclared name 'g' (and 199 more entries of this template)"


def test_cli_exit_2_with_field_and_line(tmp_path):
    spec = write_spec(tmp_path, CHAIN_BAD)
    proc = cdyn_process("check", spec)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{spec}:8: constraints.holonomic[i=7]:" in proc.stderr
    proc = cdyn_process("check", CHAIN, "--set", "N=2.5")
    assert proc.returncode == 2 and f"{CHAIN}:7: indices.i:" in proc.stderr


def test_a_parameter_used_only_as_an_index_bound_is_not_called_unused():
    """The shipped chain uses N only in `indices: {i: 1..N}`: every check and run warned
    that nothing uses N. A bound of an index range, or of an entry's `for` clause, is a
    use; a parameter nothing names at all is still reported."""
    assert not [w for w in load_spec(CHAIN).warnings if "'N'" in w]
    text = CHAIN.read_text().replace("parameters: {", "parameters: {unused_k: 1, ")
    assert "unused_k" in text  # the shipped chain keeps its parameters in one flow mapping
    assert [w for w in load_spec_text(text).warnings if "'unused_k'" in w]


def test_an_empty_index_range_is_reported_at_the_range():
    """`indices: {i: N..1}` with N = 3 said only "coordinates: must list at least one
    coordinate" (the knock-on problem); the cause is the empty range, at its line."""
    text = ("parameters: {N: 3}\nindices: {i: N..1}\ncoordinates: [\"x[i]\"]\n"
            "initial: {q: {\"x[i]\": 0}, q_dot: {\"x[i]\": 0}}\n")
    found = problems(text)
    assert found[0].field == "indices.i" and found[0].line == 2
    assert "empty" in found[0].message
