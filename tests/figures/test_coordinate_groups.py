"""Coordinates of different units, or without units of scales orders of magnitude apart,
are drawn on separate axes: a turntable's angle winding up to about 150 rad no longer
flattens its lengths of about 1 into a line. With the spec's `units` the groups follow the
units (recorded in the file); without, the largest magnitudes (a gap of more than a factor
SCALE_GAP); a family whose members spread evenly over a range stays on one axis.

The drawn lines are compared with the columns of the result file read with h5py.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from cdyn.engine.figures import run_panels, run_plots
from cdyn.engine.figures._common import load_run
from cdyn.engine.figures.coordinate_groups import SCALE_GAP, coordinate_groups
from tests.helpers import cli_ok, write_spec

#: th driven by a constant torque (th = 15 t^2: 154 rad at t = 3.2); x, y a unit circle.
TURNTABLE = """
cdyn: 1
name: turntable
coordinates: [th, x, y]
forces: ["30", "-x", "-y"]
initial: {q: {th: 0, x: 1, y: 0}, q_dot: {th: 0, x: 0, y: 1}}
simulate: {t_end: 3.2}
output: {samples: 321}
"""


@pytest.fixture
def axes(monkeypatch):
    """The axes (those shown) of the next run figure saved."""
    seen: list = []
    real = run_plots.save_figure

    def capture(fig, *args, **kwargs):
        seen.extend(ax for ax in fig.get_axes() if ax.axison)
        return real(fig, *args, **kwargs)

    monkeypatch.setattr(run_plots, "save_figure", capture)
    return seen


def _run(tmp_path, text):
    out = tmp_path / "turntable.h5"
    cli_ok("run", write_spec(tmp_path, text), "-o", out, "-q", "--backend", "python")
    with h5py.File(out, "r") as f:
        q = f["q"][()]
    assert np.max(np.abs(q[:, 0])) > 100 * np.max(np.abs(q[:, 1:]))  # the premise
    return out, q


def _check_split(axes, q, angle_label: str, length_label: str):
    coordinate_axes = [ax for ax in axes if ax.get_ylabel().startswith("coordinates")]
    assert len(coordinate_axes) == 2
    angle, lengths = coordinate_axes
    assert angle.get_ylabel() == angle_label and lengths.get_ylabel() == length_label
    (th,) = angle.get_lines()
    np.testing.assert_array_equal(th.get_ydata(), q[:, 0])
    x, y = lengths.get_lines()
    np.testing.assert_array_equal(x.get_ydata(), q[:, 1])
    np.testing.assert_array_equal(y.get_ydata(), q[:, 2])
    low, high = lengths.get_ylim()
    assert high - low < 3  # the lengths fill their axis (with th on it: over 150)
    velocity_axes = [ax for ax in axes if ax.get_ylabel().startswith("velocities")]
    assert [len(ax.get_lines()) for ax in velocity_axes] == [1, 2]


def test_without_units_a_turntable_is_split_by_scale(tmp_path, axes):
    out, q = _run(tmp_path, TURNTABLE)
    cli_ok("plot", out, "-o", tmp_path / "o.png")
    _check_split(axes, q, "coordinates $q$", "coordinates $q$")
    path = axes[-1]  # no invariants: the path of x and y, not th against x
    assert (path.get_xlabel(), path.get_ylabel()) == ("x", "y")


def test_with_units_the_groups_follow_the_units(tmp_path, axes):
    out, q = _run(tmp_path, TURNTABLE + "units: {t: s, th: rad, x: m, y: m}\n")
    cli_ok("plot", out, "-o", tmp_path / "o.png", "--option", "view=timeseries",
           "--option", "invariants=none")
    _check_split(axes, q, "coordinates $q$ [rad]", "coordinates $q$ [m]")


def test_groups_by_scale_split_only_at_a_gap(tmp_path):
    """Magnitudes 1, 5, 25, 125 (no gap over SCALE_GAP) share one axis; 1 and 1000 do
    not; an exactly zero coordinate joins the smallest group."""
    out, _ = _run(tmp_path, TURNTABLE)
    run = load_run(out, "test")
    t = run.t[:, None]
    run.names = ["a", "b", "c", "d", "e", "z"]
    run.q = np.hstack([np.sin(t), 5 * np.cos(t), 25 * np.sin(t), 125 * np.cos(t),
                       1e3 * SCALE_GAP * np.sin(t), 0 * t])
    traces = [run_panels.Trace(run, "-", "one")]
    assert coordinate_groups(traces, ["a", "b", "c", "d"]) == [["a", "b", "c", "d"]]
    assert coordinate_groups(traces, ["a", "e", "z"]) == [["a", "z"], ["e"]]
    run.units = {"a": "m", "b": "rad", "c": "m"}
    assert coordinate_groups(traces, ["a", "b", "c"]) == [["a", "c"], ["b"]]
