"""`cdyn check`, the spec and the run agree on whether ``energy`` is an invariant.

Before, a damped chain (a `mass`, a `potential` and a `dissipation`) was checked as
"energy  not conserved (...); no energy invariant", then "invariants  energy" two lines
below, while the run recorded no energy invariant: the spec added ``energy`` whatever the
verdict, and only the model dropped it. Now the energy is an invariant exactly where it is
conserved, for `mass` specs as for `kinetic_energy` specs.
"""

from __future__ import annotations

import cdyn
from cdyn.engine.analysis.report import check_report
from cdyn.engine.spec.document import load_spec_text

DAMPED_CHAIN = """\
parameters: {N: 3, k: 4, c: 0.3}
indices: {i: 1..N}
coordinates: ["x[i]"]
boundary: {"x[0]": 0}
mass: ["1 for i in 1..N"]
potential: "sum(k*(x[i] - x[i-1])**2/2 for i in 1..N)"
dissipation: "sum(c*(x_dot[i] - x_dot[i-1])**2/2 for i in 1..N)"
invariants: {spread: "x[3] - x[1]"}
initial: {q: {x1: 0.1, x2: 0.2, x3: 0.4}}
simulate: {t_end: 1}
output: {samples: 11}
"""


def _line(report: str, head: str) -> str:
    return next(line for line in report.splitlines() if line.strip().startswith(head))


def test_damped_chain_has_no_energy_invariant_in_check_spec_or_run():
    spec = load_spec_text(DAMPED_CHAIN, "damped.yaml")
    report = check_report(spec)
    assert "no energy invariant" in _line(report, "energy")
    assert _line(report, "invariants").split()[1:] == ["spread"]
    assert set(spec.invariants) == {"spread"}
    result = cdyn.run(spec)
    assert result.ok, result.message
    assert set(result.invariants) == {"spread"}


def test_undamped_chain_keeps_its_conserved_energy_everywhere():
    spec = load_spec_text(DAMPED_CHAIN.replace("c: 0.3", "c: 0"), "undamped.yaml")
    report = check_report(spec)
    assert _line(report, "energy").split()[1] == "conserved:"
    assert _line(report, "invariants").split()[1:] == ["spread,", "energy"]
    result = cdyn.run(spec)
    assert result.ok, result.message
    assert set(result.invariants) == {"spread", "energy"}
