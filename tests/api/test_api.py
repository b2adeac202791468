"""The Python API (``import cdyn``): load, check, run, open_result, to_xarray,
equilibria, sweep, checked against closed forms derived here by hand.

The reference systems:

- a bead on the line y = x under the isotropic spring Q = -k q: along the line
  s = (x + y)/sqrt(2) obeys s'' = -k s, so x(t) = y(t) = x0 cos(sqrt(k) t) with
  x_dot(0) = 0 (the constraint force cancels the spring's normal part);
- the 1-D double well V = -x**2/2 + x**4/4: equilibria V' = x**3 - x = 0 at x = -1, 0, 1;
  at 0, x'' = x linearized has the root +1 (unstable); at +-1, V'' = 2 > 0, a strict
  minimum of V (Lagrange-Dirichlet: stable).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import cdyn

BEAD = textwrap.dedent("""\
    name: bead
    coordinates: [x, y]
    parameters: {k: 4, x0: 0.5}
    forces: ["-k*x", "-k*y"]
    constraints:
      holonomic: ["y - x"]
    initial:
      q: {x: x0, y: x0}
      q_dot: {x: 0, y: 0}
    simulate: {t_end: 3, rtol: 1e-11, atol: 1e-13}
    output: {samples: 61}
""")

WELL = textwrap.dedent("""\
    name: well
    coordinates: [x]
    potential: -x**2/2 + x**4/4
    equilibria:
      bounds: {x: [-3, 3]}
""")

#: The runs use rtol 1e-11: the closed form is met to a small multiple of it.
CLOSED_FORM_TOL = 1e-8


@pytest.fixture
def bead(tmp_path) -> Path:
    path = tmp_path / "bead.yaml"
    path.write_text(BEAD)
    return path


def bead_x(t, k=4.0, x0=0.5):
    return x0 * np.cos(math.sqrt(k) * t)


def test_load_applies_overrides_given_as_numbers_and_text(bead):
    spec = cdyn.load(bead, {"k": 9.0, "x0": "1/4"})
    assert float(spec.parameter_values["k"]) == 9.0
    assert float(spec.parameter_values["x0"]) == 0.25
    assert spec.coordinates == ("x", "y")


def test_a_bad_spec_raises_spec_error_naming_field_and_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("coordinates: [x]\nforces: [\"-k*x\"]\n")
    with pytest.raises(cdyn.SpecError) as info:
        cdyn.load(path)
    assert "bad.yaml:2: forces" in str(info.value)
    assert info.value.exit_code == 2


def test_overrides_for_a_loaded_spec_are_refused(bead):
    spec = cdyn.load(bead)
    with pytest.raises(cdyn.UsageError, match="already loaded"):
        cdyn.run(spec, overrides={"k": 1})


def test_run_in_memory_meets_the_closed_form_and_writes_nothing(bead, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cdyn.run(bead)
    assert r.ok and r.exit_code == 0 and r.output is None
    assert r.coordinates == ("x", "y")
    assert r.t.shape == (61,) and r.q.shape == (61, 2) and r.q_dot.shape == (61, 2)
    np.testing.assert_allclose(r.coordinate("x"), bead_x(r.t), atol=CLOSED_FORM_TOL)
    np.testing.assert_allclose(r.coordinate("y_dot"),
                               -0.5 * 2.0 * np.sin(2.0 * r.t), atol=CLOSED_FORM_TOL)
    assert set(r.residuals) == {"holonomic", "holonomic_rate"}
    assert r.residuals["holonomic"].shape == (61, 1)
    assert r.metrics["max_abs_holonomic"] < 1e-9
    assert r.summary["status"] == "ok" and r.summary["n_samples"] == 61
    assert not (tmp_path / "outputs").exists()


def test_run_options_replace_the_spec_values(bead):
    r = cdyn.run(bead, t_end=1.0, method="Radau", formulation="standard", rtol=1e-10,
                 atol=1e-12, overrides={"k": 1})
    assert r.solver["method"] == "Radau" and r.solver["formulation"] == "standard"
    assert r.t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(r.coordinate("x"), bead_x(r.t, k=1.0), atol=1e-7)


def test_run_to_a_file_then_open_result_reads_the_same_run(bead, tmp_path):
    out = tmp_path / "bead.h5"
    r = cdyn.run(bead, output=out)
    assert r.output == out and out.is_file() and r.ok
    # the arrays are read from the file on first use
    np.testing.assert_allclose(r.coordinate("x"), bead_x(r.t), atol=CLOSED_FORM_TOL)
    opened = cdyn.open_result(out)
    assert opened.status == "ok" and opened.exit_code == 0
    assert opened.coordinates == ("x", "y")
    np.testing.assert_allclose(opened.q[:, 1], bead_x(opened.t), atol=CLOSED_FORM_TOL)
    assert opened.parameters == {"k": 4.0, "x0": 0.5}
    np.testing.assert_allclose(opened.initial["q0"], [0.5, 0.5])
    assert opened.solver["rtol"] == pytest.approx(1e-11)


def test_output_true_writes_where_cdyn_run_writes(bead, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cdyn.run(bead, output=True, t_end=0.5)
    assert r.output == Path("outputs") / "bead.h5" and (tmp_path / "outputs/bead.h5").is_file()


def test_open_result_refuses_a_file_that_is_not_a_run(tmp_path):
    path = tmp_path / "x.h5"
    path.write_text("not hdf5")
    with pytest.raises(cdyn.UsageError, match="not an HDF5 file"):
        cdyn.open_result(path)


def test_non_finite_run_options_are_refused_with_their_name(bead):
    with pytest.raises(cdyn.UsageError, match="t_end: must be a finite number"):
        cdyn.run(bead, t_end=math.inf)


def test_to_xarray_has_the_run_on_named_dimensions(bead):
    pytest.importorskip("xarray")
    r = cdyn.run(bead)
    ds = r.to_xarray()
    assert list(ds["coordinate"].values) == ["x", "y"]
    np.testing.assert_allclose(ds["q"].sel(coordinate="x").values, bead_x(ds["t"].values),
                               atol=CLOSED_FORM_TOL)
    assert ds["residual_holonomic"].dims == ("t", "holonomic_row")
    assert ds.attrs["status"] == "ok"


def test_to_xarray_without_xarray_names_the_extra(bead, tmp_path):
    """The result type never depends on xarray: without it only to_xarray fails."""
    out = tmp_path / "bead.h5"
    cdyn.run(bead, output=out, t_end=0.5)
    code = textwrap.dedent(f"""
        import sys
        sys.modules["xarray"] = None  # as if not installed
        import cdyn
        r = cdyn.open_result({str(out)!r})
        assert r.q.shape == (61, 2)
        try:
            r.to_xarray()
        except ImportError as exc:
            print(exc)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "pip install 'cdyn[xarray]'" in done.stdout


def test_equilibria_of_the_double_well(tmp_path):
    path = tmp_path / "well.yaml"
    path.write_text(WELL)
    found = cdyn.equilibria(path, output=tmp_path / "well.json")
    points = sorted((s.point["x"], s.verdict) for s in found.sets)
    assert [p for p, _ in points] == pytest.approx([-1.0, 0.0, 1.0], abs=1e-9)
    verdicts = dict((round(p), v) for p, v in points)
    assert verdicts[0] == "conditionally unstable"
    # Lagrange-Dirichlet at the minima of V
    minima = [s for s in found.sets if abs(s.point["x"]) > 0.5]
    assert all(s.lagrange_dirichlet["conclusion"] == "stable" for s in minima)
    assert json.loads((tmp_path / "well.json").read_text()) == found.document
    assert "3 equilibrium set(s)" in found.table()


def test_check_returns_the_report(bead):
    text = cdyn.check(bead)
    assert "n = 2" in text and "h = 1 holonomic" in text


def test_sweep_runs_every_grid_point(bead, tmp_path):
    result = cdyn.sweep(bead, grid={"k": [1.0, 4.0]}, output=tmp_path / "sw", workers=1,
                        t_end=1.0)
    assert result.exit_code == 0 and result.counts["ok"] == 2
    summary = result.summary()
    assert list(summary["inputs"]["k"]) == [1.0, 4.0]
    for file, k in zip(summary["file"], summary["inputs"]["k"], strict=True):
        r = cdyn.open_result(tmp_path / "sw" / file)
        np.testing.assert_allclose(r.coordinate("x"), bead_x(r.t, k=k), atol=CLOSED_FORM_TOL)


def test_importing_cdyn_imports_nothing_heavy():
    """A warm `cdyn run` imports the cdyn package first: it must stay free of sympy."""
    code = ("import sys, cdyn, cdyn.engine.run.warm; "
            "print(sorted(m for m in ('sympy', 'yaml', 'scipy') if m in sys.modules)); "
            "print('run' in dir(cdyn), cdyn.__version__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env={**os.environ})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[0] == "[]"
    assert done.stdout.split("\n")[1].startswith("True ")


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        cdyn.nope  # noqa: B018


@pytest.mark.slow
def test_a_built_wheel_installs_the_cdyn_package(tmp_path):
    """``import cdyn`` after a real (non-editable) install: the wheel holds the root
    package from engine/api/root/ as ``cdyn/__init__.py`` and the API as
    ``cdyn.engine.api``, and nothing of engine/api/root/ twice."""
    import zipfile

    root = Path(__file__).resolve().parents[2]
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(root)], check=True, capture_output=True, timeout=900)
    (wheel,) = wheels.glob("cdyn-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "cdyn/__init__.py" in names and "cdyn/engine/api/running.py" in names
    assert not any(n.startswith("cdyn/engine/api/root/") for n in names)
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, capture_output=True, timeout=900)
    spec = tmp_path / "bead.yaml"
    spec.write_text(BEAD)
    code = (f"import cdyn; assert cdyn.__file__.startswith({str(target)!r}), cdyn.__file__; "
            f"r = cdyn.run({str(spec)!r}, t_end=0.5); print(r.status, r.q.shape)")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(target)})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok (61, 2)"
