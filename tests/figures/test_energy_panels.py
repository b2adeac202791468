"""The overview of a run that keeps an energy balance shows it: a damped system (the bead
on the spinning hoop, light Rayleigh damping) has no conserved energy whose drift the
drift panel could show, but its file holds E, W and B = E - E(t0) - W; the overview and
the residuals view draw E with E(t0) + W and |B| on a log axis, and the title block gives
max |B|. A run without an energy (forces only) keeps its four panels.

The drawn lines are compared with the datasets read back with h5py.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from cdyn.engine.figures import energy_panels, run_plots
from tests.helpers import SPECS, cli_ok, write_spec

HOOP = SPECS / "lagrangian" / "bead_on_spinning_hoop.yaml"
#: Two free masses under constant forces: no potential, so no energy in the file.
FORCED = """
cdyn: 1
name: forced
coordinates: [x, y]
forces: ["1", "-2"]
initial: {q: {x: 0, y: 0}, q_dot: {x: 1, y: 0}}
simulate: {t_end: 1}
output: {samples: 21}
"""


@pytest.fixture(scope="module")
def hoop(tmp_path_factory):
    out = tmp_path_factory.mktemp("energy") / "hoop.h5"
    cli_ok("run", HOOP, "--t-end", "4", "-o", out, "-q", "--backend", "python")
    with h5py.File(out, "r") as f:
        assert {"energy", "work", "energy_balance"} <= set(f)  # the premise
        assert not len(f["invariants"])  # damped: nothing conserved to drift
    return out


@pytest.fixture
def figure(monkeypatch):
    """The axes and title-block texts of the next run figure saved."""
    seen = {"axes": [], "texts": []}
    real = run_plots.save_figure

    def capture(fig, *args, **kwargs):
        seen["axes"] = [ax for ax in fig.get_axes() if ax.axison]
        seen["texts"] = [t.get_text() for t in fig.subfigs[0].texts]
        return real(fig, *args, **kwargs)

    monkeypatch.setattr(run_plots, "save_figure", capture)
    return seen


def _by_ylabel(axes, start: str):
    found = [ax for ax in axes if ax.get_ylabel().startswith(start)]
    assert len(found) == 1, [ax.get_ylabel() for ax in axes]
    return found[0]


def _check_energy_axes(axes, path):
    with h5py.File(path, "r") as f:
        energy, work, balance = (f[k][()] for k in ("energy", "work", "energy_balance"))
    ax = _by_ylabel(axes, "energy $E$")
    e_line, w_line = ax.get_lines()
    np.testing.assert_array_equal(e_line.get_ydata(), energy)
    np.testing.assert_array_equal(w_line.get_ydata(), energy[0] + work)
    # E(t0) + W lies on E: it must stay visible (a dash and its own markers).
    assert w_line.get_linestyle() != e_line.get_linestyle()
    assert w_line.get_marker() not in ("None", "", None)
    ax = _by_ylabel(axes, "energy balance")
    assert ax.get_yscale() == "log"
    bold = [ln for ln in ax.get_lines() if ln.get_linewidth() > 1]
    assert len(bold) == 1
    y = bold[0].get_ydata()
    keep = np.isfinite(y)
    assert keep.sum() >= 0.9 * len(y)  # only B(t0) = 0 exactly is left out of a log axis
    np.testing.assert_allclose(y[keep], np.maximum.accumulate(np.abs(balance))[keep],
                               rtol=0)


def test_overview_of_a_damped_run_shows_energy_and_balance(hoop, tmp_path, figure):
    cli_ok("plot", hoop, "-o", tmp_path / "o.png")
    _check_energy_axes(figure["axes"], hoop)
    with h5py.File(hoop, "r") as f:
        max_b = f["metrics"].attrs["max_abs_energy_balance"]
    assert any(f"max |B| {max_b:.2e}" in t for t in figure["texts"]), figure["texts"]


def test_residuals_view_shows_the_balance(hoop, tmp_path, figure):
    cli_ok("plot", hoop, "-o", tmp_path / "r.png", "--option", "view=residuals")
    assert len(figure["axes"]) == 3
    _by_ylabel(figure["axes"], "energy balance")


def test_overlay_draws_each_files_energy(hoop, tmp_path, figure):
    cli_ok("plot", hoop, hoop, "-o", tmp_path / "two.png")
    ax = _by_ylabel(figure["axes"], "energy $E$")
    assert len(ax.get_lines()) == 4  # E and E(t0) + W of each file


def test_a_run_without_an_energy_keeps_four_panels(tmp_path, figure):
    out = tmp_path / "forced.h5"
    cli_ok("run", write_spec(tmp_path, FORCED), "-o", out, "-q", "--backend", "python")
    with h5py.File(out, "r") as f:
        assert "energy" not in f
    cli_ok("plot", out, "-o", tmp_path / "f.png")
    assert len(figure["axes"]) == 4
    assert not any(ax.get_ylabel().startswith("energy") for ax in figure["axes"])
    assert energy_panels.balance_text({}) == ""
