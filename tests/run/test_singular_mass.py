"""A mass matrix that becomes singular along a run stops the run there, on both backends,
by the same test as at the start (numeric.mass_check), naming the coordinate, the time and
the conditioning -- not after thousands of steps with "step size too small"."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.numeric.mass_check import MASS_MIN_RECIPROCAL_CONDITION
from tests.helpers import ROOT, cli, write_spec

#: M = diag(m (2 - t), m), a unit force on x: M is singular at t = 2 and 1/cond(M) = 2 - t
#: (for 2 - t < 1), so the test trips at t = 2 - MASS_MIN_RECIPROCAL_CONDITION.
VANISHING = """\
coordinates: [x, y]
parameters: {m: 1}
mass: ["m*(2 - t)", m]
forces: ["1", "0"]
initial: {q: {x: 0, y: 0}, q_dot: {x: 0, y: 0}}
simulate: {t_end: 3}
"""
#: A few steps' worth of time before the singular instant (the run stopped at
#: 2 - 1e-10 here; the bound is loose on purpose).
EARLY = 1e-6
#: Steps the run may take: it stopped after ~110 (the former test ran 3,600 steps).
MAX_STEPS = 1000


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_mass_vanishing_along_the_run_stops_with_where_and_why(tmp_path, backend):
    if backend == "compiled" and compiler() is None:
        pytest.skip("no C compiler for the compiled backend")
    path = write_spec(tmp_path, VANISHING)
    result = cli("run", path, "-o", tmp_path / "r.h5", "--json", "--backend", backend,
                 "--formulation", "standard")
    assert result.exit_code == 3, result.output
    summary = json.loads(result.stdout)
    assert summary["solver"]["backend"] == backend
    message = summary["message"]
    assert "mass matrix is numerically singular" in message
    assert "the row of x vanishes" in message
    t_stop = float(re.search(r"at t=([0-9.eE+-]+)", message).group(1))
    assert 2 - EARLY <= t_stop <= 2, message
    cond = float(re.search(r"cond\(M\) = ([0-9.eE+-]+)", message).group(1))
    assert cond >= 1 / MASS_MIN_RECIPROCAL_CONDITION  # 1/cond(M) = 2 - t there
    assert summary["solver"]["n_steps"] < MAX_STEPS


def test_the_c_code_uses_the_python_limit():
    text = (ROOT / "engine" / "compiled" / "csrc" / "uk_dop853.c").read_text()
    value = re.search(r"#define MASS_MIN_RECIPROCAL_CONDITION (\S+)", text).group(1)
    assert float(value) == MASS_MIN_RECIPROCAL_CONDITION


def test_singular_mass_at_the_start_names_its_vanishing_row(tmp_path):
    path = write_spec(tmp_path, "coordinates: [x, y, z]\nparameters: {m: 1}\n"
                      "mass: [m*x, m, m*y]\ninitial: {q: {x: 0, y: 1, z: 0}}\n")
    result = cli("check", path)
    assert result.exit_code == 2
    assert re.search(r":3: mass: mass matrix is not positive definite at the initial state "
                     r"t=0, x=0, y=1, z=0 \(smallest eigenvalue 0\.000e\+00; the row of x "
                     r"vanishes\)", result.stderr), result.stderr
    # numerically singular but positive: the same test as along a run
    near = Path(write_spec(tmp_path, "coordinates: [x, y]\nmass: [1e-12, 1]\n", "n.yaml"))
    result = cli("check", near)
    assert result.exit_code == 2
    assert "numerically singular at the initial state" in result.stderr
    assert "the row of x vanishes" in result.stderr
