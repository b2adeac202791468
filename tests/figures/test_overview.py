"""`cdyn plot RESULT.h5`: the overview and the named views of any run, overlays, formats.

What a figure shows is checked on its data (the lines drawn against the result file read
with h5py, the measured numbers the PNG carries against the file's metrics), not on
pixels; the error paths exit 2 with a message naming the problem.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from cdyn.engine.figures import run_panels
from cdyn.engine.figures._common import load_run, new_figure, read_png_text
from cdyn.engine.io.records import write_table
from tests.helpers import cli_code_out, cli_ok, write_spec

SIGNATURES = {".png": b"\x89PNG\r\n\x1a\n", ".svg": b"<?xml", ".pdf": b"%PDF"}
#: A bead on y = x^2 with a nonholonomic constraint and its energy as invariant.
BEAD = """
cdyn: 1
name: bead_overview
coordinates: [x, y, z]
parameters: {m: 2.0, g: 9.81, p: 0.7}
mass: [m, m, m]
forces: ["0", "-m*g", "0"]
constraints:
  holonomic: ["y - x**2"]
  nonholonomic: ["z_dot - y*x_dot"]
invariants:
  E: m*(x_dot**2 + y_dot**2 + z_dot**2)/2 + m*g*y
initial:
  q: {x: 0.5, z: 0}
  q_dot: {x: p}
simulate: {t_end: 3, rtol: 1e-10, atol: 1e-12}
output: {samples: 301}
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("overview")
    spec = write_spec(folder, BEAD)
    out = {}
    for formulation in ("standard", "projection"):
        out[formulation] = folder / f"{formulation}.h5"
        cli_ok("run", spec, "-o", out[formulation], "-q", "--backend", "python",
               "--formulation", formulation)
    return out


def test_overview_png_carries_the_runs_numbers(runs, tmp_path):
    fig = tmp_path / "overview.png"
    text = cli_ok("plot", runs["standard"], "-o", fig)
    assert "overview" in text
    assert fig.read_bytes().startswith(SIGNATURES[".png"])
    meta = json.loads(read_png_text(fig)["cdyn"])
    assert meta["title"].startswith("bead_overview")
    with h5py.File(runs["standard"], "r") as f:
        m = dict(f["metrics"].attrs)
    assert meta["measured"]["status"] == ["ok"]
    assert meta["measured"]["max_abs_holonomic"] == [pytest.approx(m["max_abs_holonomic"])]
    assert meta["measured"]["growth_exponent_holonomic"] == [
        pytest.approx(m["growth_exponent_holonomic"])]


def test_residual_panel_draws_the_files_residuals(runs):
    """The bold line of |phi| is the running maximum of max_i |phi_i| read from the file."""
    run = load_run(runs["standard"], "test")
    fig = new_figure()
    ax = fig.add_subplot()
    run_panels.residual_panel(ax, [run_panels.Trace(run, "-", "standard")])
    with h5py.File(runs["standard"], "r") as f:
        phi = np.max(np.abs(f["residuals/holonomic"][()]), axis=1)
    expected = np.maximum.accumulate(phi)
    bold = [ln for ln in ax.get_lines() if ln.get_linewidth() > 1 and
            ln.get_color() == "tab:blue"]
    assert len(bold) == 1
    y = bold[0].get_ydata()
    keep = np.isfinite(y)
    np.testing.assert_allclose(y[keep], expected[keep], rtol=0)
    assert keep.sum() >= 0.9 * len(y)  # only leading exact zeros are left out


def test_thinning_keeps_the_extremes():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 1_000_003)
    y = rng.standard_normal(t.size)
    y[123_457] = 40.0
    tt, yy = run_panels.thin(t, y)
    assert len(tt) <= run_panels.MAX_POINTS + 2
    assert yy.max() == 40.0 and yy.min() == y.min()
    assert np.all(np.diff(tt) > 0)


@pytest.mark.parametrize("view, suffix, extra", [
    ("timeseries", ".svg", ["coordinates=x,y", "velocities=none"]),
    ("phase", ".pdf", ["coordinates=x"]),
    ("path", ".png", ["coordinates=x,y"]),
    ("path", ".png", []),  # three coordinates: a 3-D path
    ("residuals", ".pdf", []),
])
def test_named_views_in_every_format(runs, tmp_path, view, suffix, extra):
    fig = tmp_path / f"{view}{suffix}"
    args = ["plot", runs["standard"], runs["projection"], "-o", fig, "--option",
            f"view={view}"]
    for opt in extra:
        args += ["--option", opt]
    cli_ok(*args)
    assert fig.read_bytes().startswith(SIGNATURES[suffix])


def test_plot_name_form_is_the_same_plot(runs, tmp_path):
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    cli_ok("plot", runs["standard"], "-o", a, "--option", "view=residuals")
    cli_ok("plot", "run", runs["standard"], "-o", b, "--option", "view=residuals")
    assert a.read_bytes() == b.read_bytes()  # no timestamp, fixed SVG ids


def test_overlay_title_names_each_file(runs, tmp_path):
    fig = tmp_path / "cmp.png"
    cli_ok("plot", runs["standard"], runs["projection"], "-o", fig, "--option",
           "labels=standard,projection")
    meta = json.loads(read_png_text(fig)["cdyn"])
    assert "2 runs overlaid" in meta["title"]
    assert meta["measured"]["status"] == ["ok", "ok"]
    for got, name in zip(meta["measured"]["max_abs_holonomic"], ("standard", "projection"),
                         strict=True):
        with h5py.File(runs[name], "r") as f:
            assert got == pytest.approx(f["metrics"].attrs["max_abs_holonomic"])


@pytest.mark.parametrize("options, message", [
    (["view=spiral"], "option view: expected one of"),
    (["view=path", "coordinates=x"], "needs 2 or 3 coordinates"),
    (["coordinates=x,w"], "no coordinate 'w'"),
    (["labels=a,b,c"], "3 labels for 1 files"),
    (["colour=red"], "unknown option 'colour'"),
])
def test_bad_options_exit_2(runs, tmp_path, options, message):
    args = ["plot", runs["standard"], "-o", tmp_path / "x.png"]
    for opt in options:
        args += ["--option", opt]
    code, out = cli_code_out(*args)
    assert code == 2 and message in out, out
    assert not (tmp_path / "x.png").exists()


def test_wrong_inputs_exit_2(runs, tmp_path):
    code, out = cli_code_out("plot", runs["standard"], "-o", tmp_path / "x.jpg")
    assert code == 2 and ".png or .svg or .pdf" in out
    summary = tmp_path / "summary.h5"
    write_table(summary, {"format": "cdyn.sweep"}, {"index": np.arange(2)}, {})
    code, out = cli_code_out("plot", summary, "-o", tmp_path / "x.png")
    assert code == 2 and "stability-map" in out
    code, out = cli_code_out("plot", tmp_path / "missing.h5", "-o", tmp_path / "x.png")
    assert code == 2 and "does not exist" in out
