"""`cdyn plot RESULT.h5`: axis and legend labels carry the units a result file names.

The figure object is captured before it is written (the labels are checked on it, not on
pixels); the expected labels are written out by hand.
"""

from __future__ import annotations

import pytest

from cdyn.engine.figures import run_plots
from tests.helpers import cli_ok, write_spec

PROJECTILE = """\
name: projectile
coordinates: [x, y]
parameters: {g: 9.81, m: 2}
mass: [m, m]
forces: [0, -m*g]
initial: {q: {x: 0, y: 0}, q_dot: {x: 3, y: 4}}
simulate: {t_end: 0.5}
output: {samples: 51}
"""
UNITS = "units: {t: s, x: m, y: m, g: m/s^2, m: kg}\n"


@pytest.fixture
def labels(monkeypatch):
    """Every axes' x/y labels and legend texts of the next figure saved."""
    seen: list[dict] = []
    real = run_plots.save_figure

    def capture(fig, *args, **kwargs):
        for ax in fig.get_axes():
            legend = ax.get_legend()
            seen.append({"x": ax.get_xlabel(), "y": ax.get_ylabel(),
                         "legend": [t.get_text() for t in legend.get_texts()]
                         if legend else []})
        return real(fig, *args, **kwargs)

    monkeypatch.setattr(run_plots, "save_figure", capture)
    return seen


def result(tmp_path, text):
    out = tmp_path / "run.h5"
    cli_ok("run", write_spec(tmp_path, text), "-o", out, "-q", "--backend", "python")
    return out


def test_overview_labels_carry_the_units(tmp_path, labels):
    cli_ok("plot", result(tmp_path, PROJECTILE + UNITS), "-o", tmp_path / "o.png")
    coordinates, velocities, phase, path = labels[:4]
    assert coordinates["y"] == "coordinates $q$ [m]"
    assert coordinates["legend"] == ["x [m]", "y [m]"]
    assert velocities["y"] == "velocities $\\dot q$ [m/s]"
    assert velocities["legend"] == ["x_dot [m/s]", "y_dot [m/s]"]
    assert coordinates["x"] == velocities["x"] == "t [s]"
    # no constraints: the third panel is the phase portrait of x
    assert (phase["x"], phase["y"]) == ("x [m]", "x_dot [m/s]")
    # no invariants: the fourth panel is the path, in metres both ways
    assert (path["x"], path["y"]) == ("x [m]", "y [m]")


def test_phase_view_labels(tmp_path, labels):
    cli_ok("plot", result(tmp_path, PROJECTILE + UNITS), "-o", tmp_path / "p.png",
           "--option", "view=phase")
    assert [(a["x"], a["y"]) for a in labels[:2]] == [("x [m]", "x_dot [m/s]"),
                                                      ("y [m]", "y_dot [m/s]")]


def test_mixed_units_go_on_separate_axes_each_with_its_unit(tmp_path, labels):
    """x in m and y in ft do not share an axis (one axis has one unit): each gets its own
    panel, labelled with its unit, and so do their velocities."""
    text = PROJECTILE + "units: {t: s, x: m, y: ft}\n"
    cli_ok("plot", result(tmp_path, text), "-o", tmp_path / "t.png",
           "--option", "view=timeseries")
    assert [a["y"] for a in labels[:4]] == [
        "coordinates $q$ [m]", "coordinates $q$ [ft]", "velocities $\\dot q$ [m/s]",
        "velocities $\\dot q$ [ft/s]"]
    assert [a["legend"] for a in labels[:4]] == [["x [m]"], ["y [ft]"], ["x_dot [m/s]"],
                                                 ["y_dot [ft/s]"]]
    assert labels[-1]["x"] == "t [s]"


def test_without_units_the_labels_are_bare(tmp_path, labels):
    cli_ok("plot", result(tmp_path, PROJECTILE), "-o", tmp_path / "b.png")
    assert labels[0]["y"] == "coordinates $q$"
    assert labels[0]["legend"] == ["x", "y"]
    assert labels[0]["x"] == "t"
    assert all("[" not in a["x"] + a["y"] for a in labels)


def test_overlaid_files_with_different_units_drop_the_unit(tmp_path, labels):
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir()
    b.mkdir()
    first = result(a, PROJECTILE + UNITS)
    second = result(b, PROJECTILE + "units: {t: min, x: m, y: m}\n")
    cli_ok("plot", first, second, "-o", tmp_path / "ab.png")
    assert labels[0]["x"] == "t"
    assert labels[0]["legend"] == ["x [m]", "y [m]"]
    assert labels[1]["legend"] == ["x_dot", "y_dot"]
