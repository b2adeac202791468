"""The overview's coordinate panels stay readable for any system: a chain of 12 masses (24
coordinates) gets colours in coordinate order and a three-entry legend instead of 24
entries over the panel; a curve lying on another (two identical oscillators) is drawn
dashed on top and its legend entry says which it covers, so no listed curve is invisible;
a system without constraints gets a phase portrait instead of an empty residual panel.
Checked on the drawn lines against the result file.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from cdyn.engine.figures import run_panels
from cdyn.engine.figures._common import load_run, new_figure
from tests.helpers import cli_ok, write_spec

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
#: u and v obey the same equation from the same start: v(t) = u(t) exactly; w differs.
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


def _panel(path: Path, velocities: bool = False):
    run = load_run(path, "test")
    fig = new_figure()
    ax = fig.add_subplot()
    run_panels.time_panel(ax, [run_panels.Trace(run, "-", "one")], list(run.names),
                          velocities=velocities)
    return run, ax


@pytest.fixture(scope="module")
def chain12(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("chain") / "chain12.h5"
    cli_ok("run", CHAIN, "--set", "N=12", "-o", out, "-q", "--backend", "python",
           "--t-end", "0.2")
    return out


def test_many_coordinates_are_coloured_in_order_with_a_short_legend(chain12):
    run, ax = _panel(chain12)
    names = list(run.names)
    assert len(names) == 24 > run_panels.LEGEND_MAX
    lines = ax.get_lines()
    assert len(lines) == 24
    with h5py.File(chain12, "r") as f:
        q = f["q"][()]
    for j, line in enumerate(lines):  # each line is its coordinate's column
        np.testing.assert_array_equal(line.get_ydata(), q[:, j])
    colours = [tuple(line.get_color()) for line in lines]
    assert len(set(colours)) == 24  # no colour repeats (the 10-colour cycle would)
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["x1", "x7", "y12"]
    assert legend.get_title().get_text() == "24 curves, colour in order"


def test_velocity_panel_of_many_coordinates_has_the_same_legend(chain12):
    _, ax = _panel(chain12, velocities=True)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["x1_dot", "x7_dot",
                                                                   "y12_dot"]


def test_a_curve_on_another_is_dashed_and_says_which_it_covers(tmp_path):
    out = tmp_path / "twins.h5"
    cli_ok("run", write_spec(tmp_path, TWINS), "-o", out, "-q", "--backend", "python")
    with h5py.File(out, "r") as f:
        q = f["q"][()]
    assert np.max(np.abs(q[:, 1] - q[:, 2])) < 1e-12  # the spec's premise
    assert np.max(np.abs(q[:, 0] - q[:, 1])) > 0.1
    _, ax = _panel(out)
    w, u, v = ax.get_lines()
    assert w.get_linestyle() == "-" and u.get_linestyle() == "-"
    assert v.get_linestyle() == "--"  # matplotlib's name of the dash pattern
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["w", "u", "v (on u)"]
    handles = ax.get_legend().legend_handles
    assert handles[2].get_linestyle() == "--" and handles[1].get_linestyle() == "-"


def test_curves_apart_by_more_than_a_line_width_are_not_merged():
    t = np.linspace(0, 1, 101)
    base = np.sin(t)
    span = float(np.ptp(base))
    near = base + 0.5 * run_panels.COINCIDE_FRACTION * span
    apart = base + 3 * run_panels.COINCIDE_FRACTION * span
    assert run_panels.coincident([base, near, apart]) == {1: 0}


def test_without_constraints_the_residual_panel_is_the_first_phase_portrait(tmp_path,
                                                                            monkeypatch):
    """TWINS has no constraints: the bottom-left panel draws w against w_dot from the file
    instead of an empty residual panel."""
    from cdyn.engine.figures import run_plots

    out = tmp_path / "twins.h5"
    cli_ok("run", write_spec(tmp_path, TWINS), "-o", out, "-q", "--backend", "python")
    seen = []
    real = run_plots.save_figure
    monkeypatch.setattr(run_plots, "save_figure",
                        lambda fig, *a, **k: (seen.extend(fig.get_axes()), real(fig, *a, **k)))
    cli_ok("plot", out, "-o", tmp_path / "o.png")
    phase = seen[2]
    assert (phase.get_xlabel(), phase.get_ylabel()) == ("w", "w_dot")
    assert "no constraints" in phase.get_title()
    with h5py.File(out, "r") as f:
        w, w_dot = f["q"][:, 0], f["q_dot"][:, 0]
    curve = phase.get_lines()[0]
    np.testing.assert_array_equal(curve.get_xdata(), w)
    np.testing.assert_array_equal(curve.get_ydata(), w_dot)
