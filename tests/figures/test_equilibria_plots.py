"""Sweep plots that show every equilibrium set: the stability map and one-parameter curves.

The bead on the wire y = x**4 - a*x**2 (specs/stability/bead_quartic_wire.yaml), by
hand: V restricted to the wire is m*g*(x**4 - a*x**2); for a > 0 its critical points are
x = 0 (V'' = -2*m*g*a < 0: unstable) and x = +-sqrt(a/2) (V'' = 4*m*g*a > 0: stable,
asymptotically so with damping c > 0); for a <= 0 only x = 0, a minimum (stable). A map
coloured by the most stable verdict hid the unstable x = 0 between the minima; every
verdict present must be drawn at its point. Checked on the drawn artists and on the
numbers the PNG carries, not on pixels.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.analysis.verdicts import ASYMPTOTIC, STABLE, UNSTABLE
from cdyn.engine.batch.tasks import FORMAT, FORMAT_VERSION
from cdyn.engine.figures._common import read_png_text
from cdyn.engine.io.records import write_table
from tests.helpers import cli_code_out, cli_ok

ROOT = Path(__file__).resolve().parents[2]
BEAD = ROOT / "specs" / "stability" / "bead_quartic_wire.yaml"


def bead_counts(a: float, c: float) -> dict[str, int]:
    """Equilibrium sets of each verdict of the bead, from the hand derivation above."""
    if a <= 0:
        return {STABLE: 1}
    return {(ASYMPTOTIC if c > 0 else STABLE): 2, UNSTABLE: 1}


def write_bead_summary(folder: Path, grid: list[tuple[float, ...]], names: list[str],
                       failed: tuple[int, ...] = ()) -> Path:
    """A sweep summary (the layout `cdyn sweep --task equilibria` writes) holding the
    hand-derived verdict counts of the bead at each grid point."""
    n = len(grid)
    point = [dict(zip(names, g, strict=True)) for g in grid]
    counts = [bead_counts(p.get("a", 1.0), p.get("c", 0.0)) for p in point]
    verdicts = {v: np.array([np.nan if i in failed else cs.get(v, 0)
                             for i, cs in enumerate(counts)], dtype=float)
                for v in (ASYMPTOTIC, STABLE, UNSTABLE, "conditionally inconclusive")}
    verdicts["sets"] = np.array([sum(cs.values()) for cs in counts], dtype=float)
    path = folder / "summary.h5"
    write_table(path, {"format": FORMAT, "format_version": FORMAT_VERSION,
                       "task": "equilibria", "swept": json.dumps(names),
                       "spec_name": "bead_quartic_wire", "n_tasks": n, "n_rows": n,
                       "all_done": True},
                {"index": np.arange(n, dtype=np.int64),
                 "file": [f"task-{i}.h5" for i in range(n)],
                 "spec": ["bead_quartic_wire"] * n, "task": ["equilibria"] * n,
                 "status": ["failed" if i in failed else "ok" for i in range(n)],
                 "message": [""] * n, "resumed": np.zeros(n, dtype=bool)},
                {"inputs": {k: np.array([g[j] for g in grid], dtype=float)
                            for j, k in enumerate(names)},
                 "metrics": {"max_abs_holonomic": np.array([1e-12 * (1 + i)
                                                            for i in range(n)])},
                 "cost": {}, "verdicts": verdicts})
    return path


def _measured(png: Path) -> dict:
    return json.loads(read_png_text(png)["cdyn"])["measured"]


def _point(measured: dict, **where) -> dict:
    hits = [p for p in measured["points"]
            if all(abs(p[k] - v) < 1e-12 for k, v in where.items())]
    assert len(hits) == 1, measured["points"]
    return hits[0]["verdicts"]


GRID = [(a, c) for c in (0.0, 0.5) for a in (-1.0, 1.0, 2.0)]


def test_map_shows_the_unstable_top_and_the_stable_minima_at_one_point(tmp_path):
    summary = write_bead_summary(tmp_path, GRID, ["a", "c"])
    png = tmp_path / "map.png"
    cli_ok("plot", "stability-map", summary, "-o", png)
    measured = _measured(png)
    for a, c in GRID:
        assert _point(measured, x=a, y=c) == bead_counts(a, c)
    # Every verdict is counted at every point where it occurs (not only the "best").
    assert measured[UNSTABLE] == 4  # a = 1, 2 at both c
    assert measured[STABLE] == 4  # a = -1 at both c, a = 1, 2 at c = 0
    assert measured[ASYMPTOTIC] == 2


def test_map_draws_one_stripe_per_verdict_and_the_legend_outside(tmp_path, monkeypatch):
    """On the artists: at (a, c) = (1, 0) a stable stripe and an unstable stripe, and the
    legend's box lies right of the axes."""
    import matplotlib.pyplot as plt

    seen = {}

    def keep(fig, *args, **kwargs):  # look at the figure before it is written and closed
        fig.canvas.draw()
        ax = fig.axes[0]
        seen["stripes"] = {c.get_gid(): c.get_offsets().data.copy() for c in ax.collections
                           if (c.get_gid() or "").startswith("verdict ")}
        seen["legend"] = ax.get_legend().get_window_extent()
        seen["axes"] = ax.get_window_extent()
        plt.close(fig)

    monkeypatch.setattr("cdyn.engine.figures._common.save_figure", keep)
    summary = write_bead_summary(tmp_path, GRID, ["a", "c"])
    cli_ok("plot", "stability-map", summary, "-o", tmp_path / "map.png")
    stripes = seen["stripes"]

    def has(gid, point):
        return gid in stripes and any(np.allclose(p, point) for p in stripes[gid])

    assert has(f"verdict {STABLE} slot 0 of 2", (1.0, 0.0))
    assert has(f"verdict {UNSTABLE} slot 1 of 2", (1.0, 0.0))
    assert has(f"verdict {ASYMPTOTIC} slot 0 of 2", (1.0, 0.5))
    assert has(f"verdict {STABLE} slot 0 of 1", (-1.0, 0.0))
    assert not any(np.allclose(p, (-1.0, 0.0)) for gid, ps in stripes.items()
                   if UNSTABLE in gid for p in ps)
    assert seen["legend"].x0 >= seen["axes"].x1


def test_one_parameter_sweep_is_drawn_as_counts_against_it(tmp_path):
    a_values = [-1.0, -0.5, 0.0, 0.5, 1.0]
    summary = write_bead_summary(tmp_path, [(a,) for a in a_values], ["a"])
    png = tmp_path / "curve.png"
    out = cli_ok("plot", "stability-map", summary, "-o", png)
    assert "against a" in out
    measured = _measured(png)
    assert measured["x_values"] == a_values
    assert measured["counts"][UNSTABLE] == [0, 0, 0, 1, 1]
    assert measured["counts"][STABLE] == [1, 1, 1, 2, 2]


def test_one_parameter_sweep_metric_curve(tmp_path):
    summary = write_bead_summary(tmp_path, [(2.0,), (0.5,), (1.0,)], ["a"], failed=(2,))
    png = tmp_path / "metric.png"
    cli_ok("plot", "stability-map", summary, "-o", png, "--option",
           "metric=max_abs_holonomic", "--option", "log=metric")
    measured = _measured(png)
    # Sorted by the parameter; the failed task (a = 1) has no point on the curve.
    assert measured["max_abs_holonomic"]["x"] == [0.5, 2.0]
    np.testing.assert_allclose(measured["max_abs_holonomic"]["values"], [2e-12, 1e-12])
    assert measured["n_failed"] == 1
    code, text = cli_code_out("plot", "stability-map", summary, "-o", png, "--option",
                              "log=y")
    assert code == 2 and "axes x and metric" in text


@pytest.mark.slow
def test_bead_sweep_map_end_to_end(tmp_path):
    """`cdyn sweep --task equilibria` of the bead, then the map: at a = 1 the unstable
    x = 0 and the two stable minima are both drawn."""
    out = tmp_path / "sweep"
    cli_ok("sweep", BEAD, "--task", "equilibria", "--grid", "a=-1,1", "--grid", "c=0,0.5",
           "--workers", "2", "-o", out, "--quiet")
    png = tmp_path / "map.png"
    cli_ok("plot", "stability-map", out, "-o", png)
    measured = _measured(png)
    for a in (-1.0, 1.0):
        for c in (0.0, 0.5):
            assert _point(measured, x=a, y=c) == bead_counts(a, c)
