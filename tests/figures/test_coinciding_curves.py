"""Curves that lie on each other stay visible: the drifts of several invariants at rounding
level (an angular momentum's and the energy's) are one line on the page, and a coordinate
that equals another does so too in an overlay (whose dashes name the files, so it cannot be
dashed). Each such curve carries its own open marker, shifted along the curve, and the
legend shows it.

Premises (the curves do coincide) are checked on the result file read with h5py.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from cdyn.engine.figures import run_panels
from cdyn.engine.figures._common import load_run, new_figure
from tests.helpers import cli_ok, write_spec

#: A particle in a central potential: its energy (added by cdyn), L_z, and E2 = the
#: energy written out again; E2's drift is the energy's, L_z's is at the same level.
CENTRAL = """
cdyn: 1
name: central
coordinates: [x, y]
potential: (x**2 + y**2)/2
invariants:
  L_z: x*y_dot - y*x_dot
  E2: (x**2 + y**2 + x_dot**2 + y_dot**2)/2
initial: {q: {x: 1, y: 0}, q_dot: {x: 0, y: 1}}
simulate: {t_end: 10, rtol: 1e-10, atol: 1e-12}
output: {samples: 401}
"""
#: u and v obey the same equation from the same start: v(t) = u(t) exactly.
TWINS = """
cdyn: 1
name: twins
coordinates: [w, u, v]
forces: ["-4*w", "-u", "-v"]
initial:
  q: {w: 0.5, u: 1, v: 1}
  q_dot: {w: 0, u: 0, v: 0}
simulate: {t_end: 3}
output: {samples: 61}
"""


def _result(tmp_path, text, name):
    out = tmp_path / f"{name}.h5"
    cli_ok("run", write_spec(tmp_path, text, f"{name}.yaml"), "-o", out, "-q",
           "--backend", "python")
    return out


def _marker(line) -> str | None:
    marker = line.get_marker()
    return None if marker in (None, "", "None", " ") else marker


@pytest.fixture(scope="module")
def central(tmp_path_factory):
    return _result(tmp_path_factory.mktemp("central"), CENTRAL, "central")


def test_coinciding_drifts_each_carry_their_own_marker(central):
    run = load_run(central, "test")
    names = sorted(run.invariants)
    assert names == ["E2", "L_z", "energy"]
    with h5py.File(central, "r") as f:
        e2, energy = f["invariants/E2"][()], f["invariants/energy"][()]
    assert np.max(np.abs(e2 - energy)) < 1e-14  # the premise: one curve on the page
    fig = new_figure()
    ax = fig.add_subplot()
    run_panels.drift_panel(ax, [run_panels.Trace(run, "-", "one")], names)
    bold = [ln for ln in ax.get_lines() if ln.get_linewidth() > 1]
    assert len(bold) == 3
    markers = [_marker(ln) for ln in bold]
    assert None not in markers and len(set(markers)) == 3
    # Shifted along the curve: the markers of coinciding curves do not sit on each other.
    assert len({ln.get_markevery()[0] for ln in bold}) == 3
    handles = ax.get_legend().legend_handles
    assert [_marker(h) for h in handles] == markers


def test_a_lone_curve_has_no_markers(central):
    run = load_run(central, "test")
    fig = new_figure()
    ax = fig.add_subplot()
    run_panels.drift_panel(ax, [run_panels.Trace(run, "-", "one")], ["L_z"])
    assert all(_marker(ln) is None for ln in ax.get_lines())


def test_a_covering_coordinate_has_markers_in_an_overlay(tmp_path):
    out = _result(tmp_path, TWINS, "twins")
    run = load_run(out, "test")
    fig = new_figure()
    ax = fig.add_subplot()
    traces = [run_panels.Trace(run, style, label)
              for style, label in (("-", "a"), ("--", "b"))]
    run_panels.time_panel(ax, traces, ["w", "u", "v"], velocities=False)
    lines = ax.get_lines()
    assert len(lines) == 6
    for k, trace in enumerate(traces):
        w, u, v = lines[3 * k:3 * k + 3]
        assert _marker(w) is None and _marker(u) is None
        assert _marker(v) is not None  # v lies on u: its markers show it
        # The file's own dash (matplotlib names "-" and "--" so too).
        assert v.get_linestyle() == u.get_linestyle() == trace.style
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["w", "u", "v (on u)"]
    assert _marker(ax.get_legend().legend_handles[2]) is not None
