"""A spec's `units` in the run file: the ``units`` attributes, ``coordinate_units`` and
``parameter_units``; without `units` the bracket notation stays as it was.

Expectations are written out by hand (the unit texts joined as the results format says);
the file is read with h5py and with xarray, not with cdyn's reader.
"""

from __future__ import annotations

import json

import h5py
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run import warm
from tests.helpers import cli_code_out, cli_ok, write_spec

PROJECTILE = """\
name: projectile
coordinates: [x, y]
parameters: {g: 9.81, m: 2}
mass: [m, m]
forces: [0, -m*g]
initial: {q: {x: 0, y: 0}, q_dot: {x: 3, y: 4}}
simulate: {t_end: 0.5}
output: {samples: 51, include: [q_ddot]}
"""
UNITS = "units: {t: s, x: m, y: m, g: m/s^2, m: kg}\n"
#: A pendulum on a cart: a length and an angle, so q has no single unit.
CART = """\
name: cart
coordinates: [s, th]
parameters: {g: 9.81}
mass: identity
forces: [0, -g*sin(th)]
initial: {q: {s: 0, th: 0.3}, q_dot: {s: 0, th: 0}}
simulate: {t_end: 0.5}
output: {samples: 51}
units: {t: min, th: rad, s: "km h"}
"""


def run(tmp_path, text, *flags):
    spec = write_spec(tmp_path, text)
    out = tmp_path / "run.h5"
    cli_ok("run", spec, "-o", out, "-q", *flags)
    return out


def test_units_go_into_the_attributes(tmp_path):
    path = run(tmp_path, PROJECTILE + UNITS, "--backend", "python")
    with h5py.File(path, "r") as f:
        units = {k: f[k].attrs["units"] for k in ("t", "q", "q_dot", "q_ddot",
                                                   "initial/q0", "initial/q_dot0")}
        assert units == {"t": "s", "q": "m", "q_dot": "m/s", "q_ddot": "m/s^2",
                         "initial/q0": "m", "initial/q_dot0": "m/s"}
        assert [u.decode() for u in f["coordinate_units"][()]] == ["m", "m"]
        assert json.loads(f.attrs["parameter_units"]) == {"g": "m/s^2", "m": "kg"}
        # the values stay in the attribute they always had
        assert json.loads(f.attrs["parameters"]) == {"g": 9.81, "m": 2.0}


def test_xarray_reads_the_units(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")  # the engine open_dataset reads with (same extra)
    path = run(tmp_path, PROJECTILE + UNITS, "--backend", "python")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.t.attrs["units"] == "s"
        assert ds.q.attrs["units"] == "m"
        assert ds.q_dot.attrs["units"] == "m/s"
        assert ds.coordinate_units.dims == ("coordinate",)
        assert ds.coordinate_units.sel(coordinate="y").item() == "m"


def test_coordinates_of_different_units_keep_the_brackets(tmp_path):
    """q holds a length and an angle: its attribute keeps [q], t's unit is put in where
    it stands alone; a unit of several words is parenthesized when joined."""
    path = run(tmp_path, CART, "--backend", "python")
    with h5py.File(path, "r") as f:
        assert f["t"].attrs["units"] == "min"
        assert f["q"].attrs["units"] == "[q]"
        assert f["q_dot"].attrs["units"] == "[q]/min"
        assert [u.decode() for u in f["coordinate_units"][()]] == ["km h", "rad"]
        assert "parameter_units" not in f.attrs


def test_a_shared_unit_of_several_words_is_parenthesized(tmp_path):
    text = CART.replace('units: {t: min, th: rad, s: "km h"}',
                        'units: {t: "h d", th: "km h", s: "km h"}')
    path = run(tmp_path, text, "--backend", "python")
    with h5py.File(path, "r") as f:
        assert f["q"].attrs["units"] == "km h"
        assert f["q_dot"].attrs["units"] == "(km h)/(h d)"


def test_a_spec_without_units_keeps_the_bracket_notation(tmp_path):
    path = run(tmp_path, PROJECTILE, "--backend", "python")
    with h5py.File(path, "r") as f:
        assert f["t"].attrs["units"] == "[t]"
        assert f["q"].attrs["units"] == "[q]"
        assert f["q_dot"].attrs["units"] == "[q]/[t]"
        assert f["q_ddot"].attrs["units"] == "[q]/[t]^2"
        assert "coordinate_units" not in f
        assert "parameter_units" not in f.attrs


def test_only_coordinates_without_time(tmp_path):
    text = PROJECTILE + "units: {x: m, y: m}\n"
    path = run(tmp_path, text, "--backend", "python")
    with h5py.File(path, "r") as f:
        assert f["t"].attrs["units"] == "[t]"
        assert f["q_dot"].attrs["units"] == "m/[t]"


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
def test_a_warm_run_writes_the_cold_runs_units(tmp_path, fresh_library_cache, monkeypatch):
    """The second run of one input is warm (from the manifest, no spec parsed): the
    same units."""
    import cdyn.engine.spec.document as spec_module

    spec = write_spec(tmp_path, PROJECTILE + UNITS)
    outs = [tmp_path / "cold.h5", tmp_path / "warm.h5"]
    assert cli_code_out("run", spec, "-o", outs[0], "-q", "--backend", "compiled")[0] == 0
    assert warm.lookup(spec, {})[1] is not None, "the second run would not be warm"

    def refuse(*args, **kwargs):
        raise AssertionError("the warm run parsed the spec")

    monkeypatch.setattr(spec_module, "load_spec", refuse)
    monkeypatch.setattr(spec_module, "load_spec_text", refuse)
    assert cli_code_out("run", spec, "-o", outs[1], "-q", "--backend", "compiled")[0] == 0
    seen = []
    for path in outs:
        with h5py.File(path, "r") as f:
            seen.append(({k: f[k].attrs["units"] for k in ("t", "q", "q_dot", "q_ddot")},
                         list(f["coordinate_units"][()]), f.attrs["parameter_units"],
                         f.attrs["data_sha256"]))
    assert seen[0] == seen[1]
    assert seen[0][0]["q_dot"] == "m/s"
