"""Equilibria defects: sweeps of equilibria tasks on a Dask LocalCluster (daemonic
workers may not fork the symbolic solve's time limit), a multiple root counted once, the
notes in every output form, the "where" column of a set without equations."""

from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest

from cdyn.engine.analysis.classify import analyze, format_table, public
from cdyn.engine.analysis.equilibria import _merge_multiple_roots
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import ROOT, cdyn_process

HOOP = ROOT / "specs" / "stability" / "spinning_hoop.yaml"
EX04A = ROOT / "specs" / "paper" / "ex04a_free_particle_nonholonomic.yaml"


def test_equilibria_sweep_on_a_dask_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "eq"
    env = {**os.environ, "CDYN_CACHE_DIR": str(tmp_path / "cache")}
    result = cdyn_process("sweep", HOOP, "--grid", "Omega2=4,20", "--task", "equilibria",
                          "--scheduler", "local", "--workers", "1", "-o", out, "--quiet",
                          env=env, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "daemonic" not in result.stdout + result.stderr
    with h5py.File(out / "summary.h5", "r") as f:
        stable = f["verdicts"]["conditionally stable"][()]
        unstable = f["verdicts"]["conditionally unstable"][()]
        status = [s.decode() if isinstance(s, bytes) else str(s) for s in f["status"][()]]
    assert status == ["ok", "ok"]
    # W = V - T0 (see the spec): Omega2 = 4 < g/R: bottom stable, theta = +-pi unstable;
    # Omega2 = 20: bottom and +-pi unstable, the side equilibria +-acos(g/(R Omega2)) stable
    assert stable[0] >= 1 and unstable[0] >= 1
    assert stable[1] >= 2 and unstable[1] >= 2


def test_a_triple_root_found_on_both_sides_is_one_root():
    # F(x) = x^3 (x - 2): least squares stops near x ~ 1e-3, on either side of the
    # triple root 0; the simple root 2 stays apart
    def fun(x):
        return np.array([x[0] ** 3 * (x[0] - 2)])

    def fjac(x):
        return np.array([[4 * x[0] ** 3 - 6 * x[0] ** 2]])

    found = [np.array([1.1e-3]), np.array([-0.9e-3]), np.array([0.5e-3]), np.array([2.0])]
    merged = _merge_multiple_roots(found, (fun, fjac))
    assert len(merged) == 2 and any(abs(x[0] - 2.0) < 1e-12 for x in merged)


CUBE = """
cdyn: 1
name: cube
coordinates: [x]
parameters: {k: 1}
mass: [1]
potential: "k*x**4/4"
initial: {q: {x: 0.1}, q_dot: {x: 0}}
simulate: {t_end: 1}
"""


def test_notes_are_in_the_json_and_the_h5(tmp_path):
    doc, notes = analyze(load_spec_text(CUBE))
    assert notes and public(doc)["notes"] == notes
    assert any("1 distinct root(s)" in n for n in notes)
    out = tmp_path / "eq.h5"
    env = {**os.environ, "CDYN_CACHE_DIR": str(tmp_path / "cache")}
    spec = tmp_path / "cube.yaml"
    spec.write_text(CUBE)
    result = cdyn_process("equilibria", spec, "--json", "-o", out, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    printed = json.loads(result.stdout)
    with h5py.File(out, "r") as f:
        stored = f.attrs["notes"]
        stored = stored.decode() if isinstance(stored, bytes) else str(stored)
        document = json.loads(f.attrs["document"])
    assert printed["notes"] == document["notes"] == notes
    assert stored == "; ".join(notes)
    assert printed["sets"][0]["proof"] == "Lagrange-Dirichlet"  # k x^4/4: order 4


def test_where_column_of_a_surface_without_equations():
    doc, notes = analyze(load_spec(EX04A))
    (s,) = doc["sets"]
    assert s["equations"] == [] and s["_shape"] == "surface"
    row = format_table(doc, notes).splitlines()[2]
    assert "surface: every x, y, z" in row
