"""Spec checks around indexed families and the dissipation, each at the field the user wrote.

- `boundary`: a value with an undeclared name is blamed on the boundary entry (it was
  blamed on the constraint whose reference reached it); an entry no reference reaches is a
  warning at its line;
- an empty index range names the range's line and the parameter values that emptied it;
- the residual table of `cdyn check` names expanded constraints as errors do
  (``constraints.holonomic[i=3]``, not ``constraints.holonomic[2]``);
- a `dissipation` whose d2D/dq_dot2 has a negative eigenvalue at the initial state is
  refused at its line.
"""

from __future__ import annotations

import pytest

from cdyn.engine.analysis.report import check_report
from cdyn.engine.batch.plan import make_plan
from cdyn.engine.batch.tasks import make_tasks
from cdyn.engine.errors import SpecError
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import SPECS, cdyn_process, write_spec

CHAIN = SPECS / "families" / "chain.yaml"
RING = SPECS / "families" / "ring.yaml"


def problems(text: str, overrides: dict | None = None) -> list:
    with pytest.raises(SpecError) as info:
        load_spec_text(text, "s.yaml", overrides=overrides)
    return info.value.problems


def chain(boundary: str) -> str:
    """The shipped chain with its `boundary` line replaced by ``boundary`` (line 9)."""
    lines = CHAIN.read_text().splitlines()
    (k,) = [k for k, line in enumerate(lines) if line.startswith("boundary:")]
    assert k == 8
    lines[k] = boundary
    return "\n".join(lines) + "\n"


# --- boundary -------------------------------------------------------------------------------
def test_an_undeclared_name_in_a_boundary_value_is_blamed_on_the_boundary_entry():
    found = problems(chain('boundary: {"x[0]": 0, "y[0]": LL}'))
    assert [(p.field, p.line) for p in found] == [("boundary.y[0]", 9)]
    assert found[0].message == ("undeclared name 'LL' in the boundary value; did you mean "
                                "'L'?")


def test_the_cli_reports_the_boundary_entry_and_exits_2(tmp_path):
    path = write_spec(tmp_path, chain('boundary: {"x[0]": zzz, "y[0]": 0}'), "chain.yaml")
    result = cdyn_process("check", path)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"{path}:9: boundary.x[0]: undeclared name 'zzz' in the boundary value"]


def test_boundary_values_may_use_every_declared_kind_of_name():
    """Parameters, a parameter family's member written out, a definition, coordinates and
    their velocities, t, pi, functions, sums and family members are all declared: no
    boundary value using them is refused (the check must not refuse a valid spec)."""
    text = ("parameters: {N: 3, L: 1, \"w[i]\": i*L}\nindices: {i: 1..N}\n"
            "coordinates: [\"x[i]\", s]\ndefinitions: {d: 2*s}\n"
            "boundary: {\"x[0]\": \"L*sin(t) + pi*w2 + d + s_dot + x1 + x_dot[1] + "
            "sum(w[j] for j in 1..N)\", \"x[N+1]\": \"x[0]\"}\n"
            "forces: {\"x[i]\": \"x[i-1] - 2*x[i] + x[i+1]\", s: 0}\n"
            "initial: {q: {\"x[i]\": 0, s: 0}, q_dot: {\"x[i]\": 0, s: 0}}\n")
    spec = load_spec_text(text)
    assert spec.n == 4
    assert not [w for w in spec.warnings if "boundary" in w]
    # x[N+1] stands for x[0]'s value: x3's force holds it (and x1's the same value).
    assert spec.forces[2].has(spec.parameters["L"]) and spec.forces[0].has(spec.q[3])


def test_a_boundary_entry_no_reference_reaches_is_a_warning_at_its_line():
    spec = load_spec_text(chain('boundary: {"x[0]": 0, "y[0]": 0, "x[99]": 1}'), "c.yaml")
    found = [w for w in spec.warnings if "boundary" in w]
    assert len(found) == 1
    assert found[0].startswith("c.yaml:9: boundary.x[99]: no reference reaches x[99]")
    assert "no effect" in found[0]
    # The shipped chain reaches both of its entries, and the ring needs none.
    for path in (CHAIN, RING):
        assert not [w for w in load_spec(path).warnings if "boundary" in w]


def test_a_boundary_entry_reached_only_through_another_counts_as_used():
    text = ("parameters: {N: 2}\nindices: {i: 1..N}\ncoordinates: [\"x[i]\"]\n"
            "boundary: {\"x[0]\": \"x[-1]\", \"x[-1]\": 0, \"x[N+1]\": 0}\n"
            "forces: {\"x[i]\": \"x[i-1] - x[i]\"}\n"
            "initial: {q: {\"x[i]\": 0}, q_dot: {\"x[i]\": 0}}\n")
    warnings = [w for w in load_spec_text(text).warnings if "boundary" in w]
    assert len(warnings) == 1 and "boundary.x[N+1]" in warnings[0]


# --- empty ranges ------------------------------------------------------------------------
@pytest.mark.parametrize("N, shown", [(0, "1..0"), (-2, "1..-2")])
def test_an_empty_range_from_set_names_the_range_line_and_the_value(N, shown):
    with pytest.raises(SpecError) as info:
        load_spec(CHAIN, {"N": str(N)})
    (p,) = info.value.problems
    assert (p.field, p.line) == ("indices.i", 7)
    assert p.message == (f"the range 1..N is {shown}, empty (its end is below its start) "
                         f"at N = {N} (--set N={N})")


def test_a_sweep_point_that_empties_the_range_fails_with_the_same_message():
    spec = load_spec(CHAIN)
    tasks = make_tasks(spec, make_plan(spec, grid=["N=0,2"]))
    with pytest.raises(SpecError) as info:
        tasks[0].load()
    (p,) = info.value.problems
    assert (p.field, p.line) == ("indices.i", 7) and "1..0, empty" in p.message
    assert tasks[1].load().n == 4


def test_an_empty_periodic_range_is_reported_once_at_its_line():
    with pytest.raises(SpecError) as info:
        load_spec(RING, {"N": "0"})
    (p,) = info.value.problems
    assert (p.field, p.line) == ("indices.i", 15)
    assert p.message.startswith("a periodic index needs at least one value: the range "
                                "1..N is 1..0")


# --- the residual table's names -------------------------------------------------------------
def line_spec(tolerance: float, holonomic: str = '\n    - "x[i] - i"\n'
              '    - "y[i] + i*x[i] - 2*i*i"') -> str:
    """Two entries expanded over i (lines 6 and 7); x3 and y3 miss their constraints."""
    return f"""\
parameters: {{N: 3}}
indices: {{i: 1..N}}
coordinates: ["x[i]", "y[i]"]
constraints:
  holonomic:{holonomic}
initial:
  q: {{x1: 1, x2: 2, x3: 3.5, y1: 1, y2: 4, y3: 9}}
  q_dot: {{"x[i]": 0, "y[i]": 0}}
  consistency: check
  tolerance: {tolerance}
"""


def test_check_names_the_worst_residual_by_its_expanded_entry():
    """x3 = 3.5 misses x3 - 3 = 0 by 0.5; y3 = 9 misses y3 + 3*x3 - 18 = 0 by 1.5 (by
    hand: 9 + 10.5 - 18), the largest; every other residual is 0."""
    spec = load_spec_text(line_spec(2))
    names = [f"constraints.holonomic[i={i}] (line {line})" for line in (6, 7)
             for i in (1, 2, 3)]
    assert spec.constraint_names() == (tuple(names), ())
    report = check_report(spec)
    assert ("residuals     max 1.500e+00 (constraints.holonomic[i=3] (line 7)); tolerance 2"
            in report), report


def test_a_violated_expanded_constraint_is_named_like_its_errors():
    with pytest.raises(SpecError) as info:
        check_report(load_spec_text(line_spec(1)))
    (p,) = info.value.problems
    assert p.message == ("violates constraints.holonomic[i=3] (line 7): residual "
                         "1.500e+00 > tolerance 1 (consistency: check)")
    # The same constraint's spec error carries the same name (without the line: errors
    # give it separately).
    bad = problems(line_spec(1, '\n    - "x[i] - i"\n    - "y[i] + zzz"'))
    assert {p.field for p in bad} == {"constraints.holonomic[i=1]"}


def test_items_of_one_entry_and_plain_entries_are_named_apart():
    spec = load_spec_text(line_spec(2, ' ["x[i] - i, y[i] + i*x[i] - 2*i*i for i in 1..2"]'))
    assert spec.constraint_names()[0] == (
        "constraints.holonomic[i=1] (item 1)", "constraints.holonomic[i=1] (item 2)",
        "constraints.holonomic[i=2] (item 1)", "constraints.holonomic[i=2] (item 2)")
    plain = load_spec_text("coordinates: [x, y]\nconstraints:\n  holonomic: [x - 1]\n"
                           "  nonholonomic: [y - 2, x_dot - y]\n"
                           "initial: {q: {x: 1, y: 2}, q_dot: {x: 2, y: 0}}\n")
    # The velocity-free "nonholonomic" entry is a holonomic row that keeps its own name.
    assert plain.constraint_names() == (
        ("constraints.holonomic[0]", "constraints.nonholonomic[0]"),
        ("constraints.nonholonomic[1]",))


# --- dissipation ------------------------------------------------------------------------------
def damped(D: str, q: str = "{x: 0.1, y: 0}", overrides: dict | None = None):
    text = ("coordinates: [x, y]\nparameters: {c: 0.5}\n"
            "kinetic_energy: \"(x_dot**2 + y_dot**2)/2\"\n"
            f"dissipation: \"{D}\"\ninitial: {{q: {q}, q_dot: {{x: 0.2, y: 0}}}}\n")
    return load_spec_text(text, "d.yaml", overrides=overrides)


def test_a_negative_dissipation_is_refused_at_its_line():
    """C = d2D/dq_dot2 = -c I + 2 (1 + x^2) [[1, -1], [-1, 1]]: along (1, 1) its eigenvalue
    is -c = -0.5 whatever x (by hand), so D puts energy in."""
    D = "-c*(x_dot**2 + y_dot**2)/2 + (1 + x**2)*(x_dot - y_dot)**2"
    with pytest.raises(SpecError) as info:
        damped(D)
    (p,) = info.value.problems
    assert (p.field, p.line) == ("dissipation", 4)
    assert p.message.startswith("is not positive semidefinite in the velocities: "
                                "d2D/dq_dot2 has 1 negative eigenvalue, the lowest -0.5, "
                                "along x_dot, y_dot, at the initial state (x = 0.1); ")
    # A positive coefficient set on the command line is a dissipation; a negative one is
    # refused the same way.
    assert damped(D, overrides={"c": "-0.5"}).dissipation is not None
    with pytest.raises(SpecError):
        damped("c*x_dot**2/2", overrides={"c": "-1"})


def test_a_family_dissipation_names_every_negative_direction_in_short():
    """D = sum(c*x_dot[i]**2/2): C = c I, so with c = -0.1 all N = 40 eigenvalues are
    -0.1; the message counts them and lists the first velocities."""
    text = ("parameters: {N: 40, c: -0.1}\nindices: {i: 1..N}\ncoordinates: [\"x[i]\"]\n"
            "dissipation: \"sum(c*x_dot[i]**2/2 for i in 1..N)\"\n"
            "initial: {q: {\"x[i]\": 0}, q_dot: {\"x[i]\": 0}}\n")
    (p,) = problems(text)
    assert (p.field, p.line) == ("dissipation", 4)
    assert ("has 40 negative eigenvalues, the lowest -0.1, along x1_dot, x2_dot, x3_dot, "
            "x4_dot, x5_dot, x6_dot, ... (40 velocities), at the initial state (C does not "
            "depend on it)") in p.message


def test_the_cli_refuses_a_negative_dissipation_with_exit_2(tmp_path):
    path = write_spec(tmp_path, "coordinates: [x]\nparameters: {c: -0.1}\n"
                      "dissipation: c*x_dot**2/2\ninitial: {q: {x: 1}, q_dot: {x: 0}}\n")
    result = cdyn_process("check", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"{path}:3: dissipation: is not positive semidefinite")


def test_a_semidefinite_or_unevaluable_dissipation_is_accepted():
    # (x_dot - y_dot)^2: eigenvalues 0 and 4, the 0 computed in floating point.
    assert damped("3*(x_dot - y_dot)**2/7").dissipation is not None
    # C depends on y, which the spec leaves to be solved: nothing to say at the spec.
    assert damped("(y - 1)*x_dot**2", q="{x: 0.1}").dissipation is not None
    # A power-law drag has C = 0 at rest in y and 6 |x_dot| c in x: accepted, and still
    # warned about as not a quadratic form.
    spec = damped("c*Abs(x_dot)**3 + c*y_dot**4")
    assert [w for w in spec.warnings if "not a quadratic form" in w]
