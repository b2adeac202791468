"""Indexed families whose expansion would be huge are refused before the work is done.

The sizes of a family expansion were checked only after everything was built: a sum over
two clauses of 10,000 values (the 10,000 cap is per clause) grew to 1 GB in a minute and
ended in ``internal error: MemoryError``; a triple sum at N = 200, boundary values naming
the next one ten times seven deep (10^7 copies) and a chain of definitions at N = 5000 all
ran for minutes. Each is now refused while it is being produced, exit 2, naming the entry,
in seconds and modest memory (measured on an idle machine: about 3 s each, most of it the
start-up of a process that imports sympy; the definition chain about 6 s).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from cdyn.engine.spec.families import MAX_EXPANDED_TEXT, MAX_INDEX_VISITS
from cdyn.engine.spec.family_templates import MAX_RENDERED_LENGTH, MAX_SUM_TERMS
from cdyn.engine.spec.model_sections import MAX_DEFINITION_NODES_TOTAL
from tests.helpers import hang_limit
from tests.spec.helpers import errors, find, load, only
from tests.spec.test_bad_input import run_cdyn

#: Generous wall-time bound of one refused process (idle machine: 3-6 s), scaled by load.
WALL_LIMIT = 10.0
#: Peak memory of one refused process: the process alone is 70-110 MiB; the expansions
#: refused here used to grow past 1 GiB.
RSS_LIMIT = 300 * 2**20


def _boundary_tower(copies: int, depth: int) -> str:
    """Boundary values each naming the next one ``copies`` times, ``depth`` deep."""
    lines = [f'  "x[{-d}]": "' + " + ".join([f"x[{-(d + 1)}]"] * copies) + '"'
             for d in range(depth)]
    return "\n".join([*lines, f'  "x[{-depth}]": 1'])


HOSTILE = {
    # 10^8 terms from two clauses of 10,000 values each.
    "sum_two_clauses": ("""\
        parameters: {N: 3}
        indices: {i: 1..N}
        coordinates: ["x[i]"]
        potential: "sum(x[1]**2 for a in 1..10000 for b in 1..10000)"
        """, "potential", "would have 100000000 terms"),
    # 8 * 10^6 terms at N = 200.
    "sum_three_clauses": ("""\
        parameters: {N: 200}
        indices: {i: 1..N}
        coordinates: ["x[i]"]
        potential: "sum(x[i]*x[j]*x[k] for i in 1..N for j in 1..N for k in 1..N)"
        """, "potential", "would have 8000000 terms"),
    # x[0] is ten copies of x[-1], each ten copies of x[-2], ... : 10^7 copies of x[-7].
    "boundary_tower": ("parameters: {N: 3}\nindices: {i: 1..N}\ncoordinates: [\"x[i]\"]\n"
                       "boundary:\n" + _boundary_tower(10, 7) + "\n"
                       'constraints: {holonomic: ["x[i] - x[i-1]"]}\n',
                       "constraints.holonomic[i=1]",
                       f"expands to more than {MAX_RENDERED_LENGTH} characters"),
    # s5000 = x1 + ... + x5000, each definition substituted into the next: k^2 work.
    "definition_chain": ("""\
        parameters: {N: 5000}
        indices: {i: 1..N}
        coordinates: ["x[i]"]
        boundary: {"s[0]": 0}
        definitions:
          s[i]: s[i-1] + x[i]
        potential: s[N]**2
        """, "definitions.s[i=", "with the definitions it names written out"),
    # No entry at all, after 10^8 visits of the two outer clauses.
    "empty_inner_clause": ("""\
        parameters: {N: 3}
        indices: {i: 1..N}
        coordinates: ["x[i]"]
        constraints: {holonomic: ["x[1] - a for a in 1..10000 for b in 1..10000 for c in 1..0"]}
        """, "constraints.holonomic[0]", f"more than {MAX_INDEX_VISITS} combinations"),
    # 10,000 forces, each a sum of 1,000 terms: 100 million characters in all.
    "many_large_entries": ("""\
        parameters: {N: 10000}
        indices: {i: 1..N}
        coordinates: ["x[i]"]
        forces: {"x[i]": "sum(x[j] for j in 1..1000)"}
        """, "forces.x[i=", f"more than {MAX_EXPANDED_TEXT} characters"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_expansion_is_refused_fast_in_bounded_memory(name: str, tmp_path: Path):
    """Each hostile family spec exits 2 with one error naming the entry, within seconds
    and without growing to gigabytes (before: minutes, or a MemoryError)."""
    text, field, message = HOSTILE[name]
    spec = tmp_path / "hostile.yaml"
    spec.write_text(textwrap.dedent(text), encoding="utf-8")
    code, stdout, stderr, wall, rss = run_cdyn(["check", str(spec)], tmp_path, timeout=120)
    assert code == 2, stderr
    assert "internal error" not in stderr and "MemoryError" not in stderr
    errors = [line for line in stderr.splitlines() if not line.startswith("warning")]
    assert any(field in line and message in line for line in errors), stderr
    assert wall < hang_limit(WALL_LIMIT), f"{wall:.1f} s"
    assert rss < RSS_LIMIT, f"peak RSS {rss / 2**20:.0f} MiB"


def test_sum_term_cap_is_where_an_expression_can_no_longer_fit():
    """MAX_SUM_TERMS one-character terms are written out (the expression parser then
    judges them: here its node limit); one more term is refused before any is written."""
    at_cap = errors(f"""\
        coordinates: [x]
        potential: "sum(x for a in 1..{MAX_SUM_TERMS})"
        """)
    only(at_cap, 2, "potential", "too many terms")
    only(errors(f"""\
        coordinates: [x]
        potential: "sum(x for a in 1..{MAX_SUM_TERMS + 1})"
        """), 2, "potential", rf"^sum\(\.\.\. for a in 1\.\.{MAX_SUM_TERMS + 1}\) would have "
         rf"{MAX_SUM_TERMS + 1} terms")
    assert len("(" + " + ".join(["(x)"] * MAX_SUM_TERMS) + ")") <= MAX_RENDERED_LENGTH


def test_refused_definition_is_not_reported_again_as_undeclared():
    """Before, every definition after the refused link of a chain, and the potential that
    used the last one, said "undeclared name 's5000'; did you mean 's500'?" (a false
    suggestion, and a search among every name for each of thousands of entries)."""
    lines = errors("""\
        parameters: {N: 400}
        indices: {i: 1..N}
        coordinates: ["x[i]"]
        boundary: {"s[0]": 0}
        definitions:
          s[i]: s[i-1] + x[i]
        potential: s[N]
        """)
    assert len(lines) == 1, lines
    find(lines, 6, "definitions.s[i=316]", r"^has 633 nodes .*here "
         rf"{MAX_DEFINITION_NODES_TOTAL + 488}\).* \(and 84 more entries of this template\)$")
    assert "undeclared" not in lines[0]


def test_definition_family_of_ten_thousand_fits():
    """The definition caps leave room for a family of small definitions at N = 10,000
    (r2[i] = x[i]**2 + y[i]**2: 70,000 nodes together)."""
    spec = load("""\
        parameters: {N: 10000, R: 1}
        indices: {i: 1..N}
        coordinates: ["x[i], y[i]"]
        definitions:
          r2[i]: x[i]**2 + y[i]**2
        constraints: {holonomic: ["r2[N] - R**2"]}
        """)
    assert len(spec.definitions) == 10000
