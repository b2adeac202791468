"""`cdyn plot` marks a run's events on its time axes (a vertical line at each event time,
red for the stop) and counts them in the title and the PNG's numbers.

Checked on the drawn data against the event times the result file holds (read here with
h5py) and against the closed form of the spec: x = cos(omega t) passes zero at
omega t = pi / 2, then falls through x = -1/2 at omega t = 2 pi / 3, where the run stops.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from matplotlib.collections import LineCollection

from cdyn.engine.figures import run_plots
from cdyn.engine.figures._common import Options, load_run, read_png_text
from tests.helpers import cli_ok, write_spec

OMEGA = 2.0
SPEC = f"""
cdyn: 1
name: marked_oscillator
coordinates: [x]
parameters: {{w: {OMEGA}}}
forces: ["-w**2*x"]
initial: {{q: {{x: 1}}, q_dot: {{x: 0}}}}
simulate: {{t_end: 5, rtol: 1e-11, atol: 1e-12}}
output: {{samples: 101}}
events:
  - {{name: zero, when: x}}
  - {{name: late, when: "x + 0.5", direction: falling, action: stop}}
"""
#: x falls through -1/2 first at omega t = 2 pi / 3: `late` stops the run there.
T_STOP = (2 * math.pi / 3) / OMEGA


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("marks")
    out = folder / "run.h5"
    cli_ok("run", write_spec(folder, SPEC), "-o", out, "-q")
    return out


def test_the_result_holds_the_closed_form_events(result):
    with h5py.File(result, "r") as f:
        t = f["events/t"][()]
        kinds = [k.decode() for k in f["events/kind"][()]]
    assert kinds == ["record", "stop"]
    assert abs(t[0] - math.pi / 2 / OMEGA) < 1e-8 and abs(t[1] - T_STOP) < 1e-8


@pytest.mark.parametrize("view", ["overview", "timeseries", "residuals"])
def test_every_time_axis_marks_each_event(result, view):
    run = load_run(result, "run")
    opts = Options("run", {"view": view}, run_plots.OPTIONS)
    traces = run_plots._traces([run], opts)
    draw = {"overview": run_plots._overview, "timeseries": run_plots._timeseries,
            "residuals": run_plots._residuals}[view]
    fig, _ = draw(traces, opts, 1)
    with h5py.File(result, "r") as f:
        times = f["events/t"][()]
    timed = [ax for ax in fig.get_axes() if ax.get_xlabel().startswith("t")]
    assert timed
    for ax in timed:
        marks = [c for c in ax.collections
                 if isinstance(c, LineCollection) and c.get_label() == "_events"]
        xs = sorted(float(seg[0, 0]) for c in marks for seg in c.get_segments())
        assert xs == pytest.approx(sorted(times), abs=0)
        stop = [c for c in marks if np.allclose(c.get_colors()[0][:3], (0.839, 0.153, 0.157),
                                                atol=1e-2)]
        assert [float(seg[0, 0]) for c in stop for seg in c.get_segments()] == [times[1]]


def test_the_png_counts_the_events(result, tmp_path):
    fig = tmp_path / "marked.png"
    cli_ok("plot", result, "-o", fig)
    meta = json.loads(read_png_text(fig)["cdyn"])
    assert meta["measured"]["events"] == [2]
    title = run_plots._title_lines(run_plots._traces(
        [load_run(result, "run")], Options("run", {}, run_plots.OPTIONS)), "")
    assert any(line.startswith("events 2 (record 1, stop 1)") for line in title)
