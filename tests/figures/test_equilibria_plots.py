"""Sweep plots that show every equilibrium set: the stability map and one-parameter curves.

The bead on the wire y = x**4 - a*x**2 (specs/stability/bead_quartic_wire.yaml), by
hand: V restricted to the wire is m*g*(x**4 - a*x**2); for a > 0 its critical points are
x = 0 (V'' = -2*m*g*a < 0: unstable) and x = +-sqrt(a/2) (V'' = 4*m*g*a > 0: stable,
asymptotically so with damping c > 0); for a <= 0 only x = 0, a minimum (stable;
asymptotically with c > 0). A map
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
    minimum = ASYMPTOTIC if c > 0 else STABLE
    if a <= 0:
        return {minimum: 1}
    return {minimum: 2, UNSTABLE: 1}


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
    assert measured[STABLE] == 3  # c = 0
    assert measured[ASYMPTOTIC] == 3  # c = 0.5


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
    assert has(f"verdict {ASYMPTOTIC} slot 0 of 1", (-1.0, 0.5))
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


# --------------------------------------------------------------------------------------
# `cdyn plot EQUILIBRIA.json`: the sets of any spec in a projection of q
# --------------------------------------------------------------------------------------
#: Example 11 (the paper's Eqs. 181-186), by hand: the z-axis (x = y = 0) is a line of
#: equilibria the Main Result leaves undecided, and the line x = 0, z = 1/8 - 7y/4 is
#: unstable for y < 0 and y > 8 (1 + sqrt(1 + 1/56)), undecided in between. The document
#: below has the layout `cdyn equilibria --json -o` writes, with those values.
Y_B = 8 * (1 + np.sqrt(1 + 1 / 56))


def _ex11_document() -> dict:
    def line(par, parameter, verdict, regions):
        return {"kind": "continuum", "dimension": 1, "point": None,
                "equations": [], "parameters": [parameter], "parametrization": par,
                "characteristic_polynomial": "", "zero_roots": 2, "verdict": verdict,
                "main_result": verdict, "proof": "", "reason": "", "regions": regions}

    return {"spec": "ex11", "n": 3, "h": 0, "u": 1, "m": 1, "notes": [], "sets": [
        line({"x": "0", "y": "0", "z": "z"}, "z", "inconclusive", []),
        line({"x": "0", "y": "y", "z": "1/8 - 7*y/4"}, "y", UNSTABLE, [
            {"parameter": "y", "from": None, "to": 0.0, "verdict": UNSTABLE},
            {"parameter": "y", "from": 0.0, "to": Y_B, "verdict": "inconclusive"},
            {"parameter": "y", "from": Y_B, "to": None, "verdict": UNSTABLE}]),
        {"kind": "isolated", "dimension": 0, "point": {"x": 1.0, "y": 2.0, "z": -1.0},
         "equations": [], "parameters": [], "parametrization": None,
         "characteristic_polynomial": "", "zero_roots": 0, "verdict": STABLE,
         "main_result": STABLE, "proof": "", "reason": "", "regions": []},
    ]}


def test_equilibria_plot_draws_lines_as_curves_by_region(tmp_path, monkeypatch):
    doc = tmp_path / "ex11.json"
    doc.write_text(json.dumps(_ex11_document()))
    seen = {}

    def keep(fig, output, plot, meta, *args, **kwargs):
        ax = fig.axes[0]
        seen["lines"] = [(line.get_color(), np.asarray(line.get_xdata(), float),
                          np.asarray(line.get_ydata(), float)) for line in ax.get_lines()]
        seen["meta"] = meta
        import matplotlib.pyplot as plt

        plt.close(fig)

    monkeypatch.setattr("cdyn.engine.figures.equilibria_plot.save_figure", keep)
    out = cli_ok("plot", doc, "-o", tmp_path / "eq.png", "--option", "x=y",
                 "--option", "y=z", "--option", "range=-5:20")
    assert "2 curves" in out and "1 markers" in out
    sets = seen["meta"]["measured"]["sets"]
    assert [s["drawn"] for s in sets] == ["curve", "curve", "marker"]
    np.testing.assert_allclose(sets[1]["boundaries"], [0.0, Y_B])
    # The pieces of the sloped line: on z = 1/8 - 7y/4, each in its region's colour.
    sloped = [(c, y, z) for c, y, z in seen["lines"] if np.ptp(y) > 0]
    assert {c for c, _, _ in sloped} == {"tab:red", "tab:orange"}
    for colour, y, z in sloped:
        np.testing.assert_allclose(z, 1 / 8 - 7 * y / 4, atol=1e-12)
        if colour == "tab:orange":  # undecided: 0 <= y <= y_b
            assert (y >= -1e-9).all() and (y <= Y_B + 1e-9).all()
        else:  # unstable: outside (0, y_b)
            assert not ((y > 1e-9) & (y < Y_B - 1e-9)).any()
    covered = np.concatenate([y for _, y, _ in sloped])
    assert covered.min() == pytest.approx(-5) and covered.max() == pytest.approx(20)
    # The z-axis is seen as the vertical line y = 0.
    vertical = [(y, z) for _, y, z in seen["lines"] if np.ptp(y) == 0]
    assert len(vertical) == 1 and np.all(vertical[0][0] == 0.0)


def test_equilibria_plot_refuses_bad_options(tmp_path):
    doc = tmp_path / "ex11.json"
    doc.write_text(json.dumps(_ex11_document()))
    for args, words in ((["--option", "x=w"], "no coordinate 'w'"),
                        (["--option", "range=3:1"], "LO < HI"),
                        (["--option", "colour=red"], "unknown option 'colour'")):
        code, text = cli_code_out("plot", doc, "-o", tmp_path / "eq.png", *args)
        assert code == 2 and words in text, text
    assert not (tmp_path / "eq.png").exists()


@pytest.mark.slow
def test_ex12_equilibria_plot_end_to_end(tmp_path):
    """`cdyn equilibria` of Example 12, then the plot: nine lines parallel to the
    x2-axis, drawn as curves, through x1 in {0, +-sqrt(k1)}, x3 in {0, +-sqrt(k3)}."""
    doc = tmp_path / "ex12.h5"
    cli_ok("equilibria", ROOT / "specs" / "paper" / "ex12_nine_lines.yaml", "-o", doc)
    png = tmp_path / "eq12.png"
    out = cli_ok("plot", doc, "-o", png, "--option", "x=x1", "--option", "y=x3")
    assert "9 curves" in out
    sets = _measured(png)["sets"]
    assert len(sets) == 9 and all(s["drawn"] == "curve" for s in sets)


def test_two_parameter_continuum_is_a_surface(tmp_path):
    """A plane of equilibria z = u + v (x = u, y = v) is drawn as a surface, in 2-D and
    on 3-D axes."""
    doc = {"spec": "plane", "n": 3, "h": 0, "u": 0, "m": 0, "notes": [], "sets": [
        {"kind": "continuum", "dimension": 2, "point": None, "equations": ["z - x - y"],
         "parameters": ["u", "v"], "parametrization": {"x": "u", "y": "v", "z": "u + v"},
         "characteristic_polynomial": "", "zero_roots": 2, "verdict": UNSTABLE,
         "main_result": UNSTABLE, "proof": "", "reason": "", "regions": []}]}
    path = tmp_path / "plane.json"
    path.write_text(json.dumps(doc))
    for extra in ([], ["--option", "z=z"]):
        png = tmp_path / f"plane{len(extra)}.png"
        out = cli_ok("plot", path, "-o", png, "--option", "x=x", "--option", "y=y", *extra)
        assert "1 surfaces" in out
        assert _measured(png)["sets"][0]["drawn"] == "surface"
