"""`cdyn workprecision`: error measures against independent references."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.analysis import workprecision as wp
from cdyn.engine.spec.document import load_spec
from tests.helpers import ROOT

EX04 = ROOT / "specs" / "workprecision" / "ex04a_closed_form.yaml"
FIG2 = ROOT / "specs" / "workprecision" / "ex01_fig2_study.yaml"
runner = CliRunner()


def test_parse_tolerances():
    assert wp.parse_tolerances("1e-4:1e-8:3") == pytest.approx([1e-4, 1e-6, 1e-8])
    assert wp.parse_tolerances("1e-6,1e-9") == [1e-6, 1e-9]
    for bad in ("abc", "-1e-3", "1e-4:1e-8"):
        with pytest.raises(Exception, match="--tolerances"):
            wp.parse_tolerances(bad)


def test_example4_scd_rises_with_tolerance():
    """Against the closed form Eq. (58): scd grows as rtol tightens and stays within
    stated bounds of the requested tolerance (-log10 rtol - 1 <= scd <= -log10 rtol + 4;
    Radau overachieves by up to ~3.5 digits here)."""
    spec = load_spec(EX04)
    tolerances = [1e-4, 1e-6, 1e-8, 1e-10]
    rows, ref = wp.study(spec, ["DOP853", "Radau"], ["standard"], tolerances)
    assert "closed form" in ref.how and not ref.double_precision_limited
    # The reference itself, by hand: Eq. (58) at t = 10.
    a, b, c, p, r, t = 0.3, -0.2, 0.4, 1.1, 0.7, 10.0
    k = p * math.sqrt(1 + c * c) / r
    expected = [k * (math.asinh(r * t + c) - math.asinh(c)) + a,
                k * (math.sqrt(1 + (r * t + c) ** 2) - math.sqrt(1 + c * c)) + b, r * t + c]
    np.testing.assert_allclose(ref.values, expected, rtol=1e-15)
    for method in ("DOP853", "Radau"):
        mine = [row for row in rows if row.method == method]
        assert all(row.status == "ok" for row in mine)
        scds = [row.scd for row in mine]
        assert scds == sorted(scds), (method, scds)
        for row in mine:
            target = -math.log10(row.rtol)
            assert target - 1 <= row.scd <= target + 4, (method, row.rtol, row.scd)
            # scd from the row's own error, independently: -log10 max |rel err|.
            assert row.mescd >= row.scd - 0.5
        assert mine[-1].n_steps > mine[0].n_steps  # tighter costs more


def test_example1_constraint_velocity_beats_standard_on_drift():
    spec = load_spec(FIG2)
    rows, ref = wp.study(spec, ["DOP853"], ["standard", "constraint-velocity"], [1e-10],
                         t_end=100)
    by = {row.formulation: row for row in rows}
    assert by["constraint-velocity"].max_abs_holonomic * 3 < by["standard"].max_abs_holonomic
    assert by["constraint-velocity"].max_abs_holonomic_rate < 1e-15
    # The computed reference says how it was obtained and that it is double-limited.
    assert ref.double_precision_limited and "DOP853" in ref.how and "Radau" in ref.how


def test_cli_writes_table_and_plot(tmp_path):
    out, png = tmp_path / "wp.h5", tmp_path / "wp.png"
    res = runner.invoke(app, ["workprecision", str(EX04), "--methods", "DOP853,RK45",
                              "--formulations", "standard", "--tolerances", "1e-5,1e-8",
                              "--repeat", "1",
                              "-o", str(out),
                              "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert "scd" in res.output and "DOP853" in res.output and "RK45" in res.output
    with h5py.File(out, "r") as f:
        assert f.attrs["format"] == "cdyn.workprecision"
        assert [m.decode() if isinstance(m, bytes) else m for m in f["rows/method"][()]] == \
            ["DOP853", "DOP853", "RK45", "RK45"]
        assert f["rows/scd"].shape == (4,)
        assert np.all(f["rows/integrate_s"][()] > 0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".cdyn-tmp")] == []


def test_cli_refuses_bad_lists(tmp_path):
    res = runner.invoke(app, ["workprecision", str(EX04), "--methods", "Euler"])
    assert res.exit_code == 2 and "unknown method 'Euler'" in res.output
    res = runner.invoke(app, ["workprecision", str(EX04), "--tolerances", "x"])
    assert res.exit_code == 2 and "--tolerances" in res.output


def test_projection_with_lsoda_is_refused(tmp_path):
    res = runner.invoke(app, ["run", str(EX04), "--method", "LSODA", "--formulation",
                              "projection", "-o", str(tmp_path / "x.h5")])
    assert res.exit_code == 2 and "LSODA" in res.output
    assert not (tmp_path / "x.h5").exists()


def test_extended_precision_reference_matches_closed_form():
    """--reference-digits: mpmath's Taylor integrator from the same double initial state
    agrees with the closed form Eq. (58) to double rounding (the closed form uses the exact
    decimal parameters; the runs start from their double values)."""
    spec = load_spec(EX04)
    rows, ref = wp.study(spec, ["DOP853"], ["standard"], [1e-12], reference_digits=25)
    assert "mpmath Taylor" in ref.how and not ref.double_precision_limited
    a, b, c, p, r, t = 0.3, -0.2, 0.4, 1.1, 0.7, 10.0
    k = p * math.sqrt(1 + c * c) / r
    expected = [k * (math.asinh(r * t + c) - math.asinh(c)) + a,
                k * (math.sqrt(1 + (r * t + c) ** 2) - math.sqrt(1 + c * c)) + b, r * t + c]
    np.testing.assert_allclose(ref.values, expected, rtol=1e-14)
    assert rows[0].scd > 11


def test_reference_digits_refused_for_large_systems(tmp_path):
    coords = ", ".join(f"x{i}" for i in range(10))
    spec_path = tmp_path / "big.yaml"
    spec_path.write_text(f"cdyn: 1\ncoordinates: [{coords}]\nsimulate: {{t_end: 1}}\n")
    res = runner.invoke(app, ["workprecision", str(spec_path), "--methods", "DOP853",
                              "--tolerances", "1e-6", "--reference-digits", "20"])
    assert res.exit_code == 2 and "n = 10 > 8" in res.output
