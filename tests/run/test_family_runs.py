"""The shipped family specs run for any N by `--set N=...`: motions against independent
references, `cdyn check` at N = 200, warm runs per N and a sweep over N."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run import warm
from tests.benchmarks.chain import chain_spec
from tests.helpers import SPECS, cli_code_out, cli_ok, read_result

CHAIN = SPECS / "families" / "chain.yaml"
RING = SPECS / "families" / "ring.yaml"
#: The motion tests compare motions, not backends: the Python backend spares a C build.
PYTHON = ("--backend", "python")
#: The chain's holonomic rows at N = 3, named by the spec's index values (i = 1, 2, 3).
FAMILY_ROWS = [f"constraints.holonomic[i={i}]" for i in (1, 2, 3)]


def test_chain_N3_moves_as_the_script_generated_chain(tmp_path):
    """The family spec and tests/benchmarks/chain.py's YAML (same system, written out by a
    script): the same motion to the runs' tolerance (rtol 1e-8)."""
    script = tmp_path / "chain3.yaml"
    script.write_text(chain_spec(3))
    cli_ok("run", CHAIN, "--set", "N=3", "-o", tmp_path / "fam.h5", "--quiet", *PYTHON)
    cli_ok("run", script, "-o", tmp_path / "ref.h5", "--quiet", *PYTHON)
    fam, ref = read_result(tmp_path / "fam.h5"), read_result(tmp_path / "ref.h5")
    assert fam["q"].shape == ref["q"].shape == (101, 6)
    np.testing.assert_allclose(fam["t"], ref["t"])
    np.testing.assert_allclose(fam["q"], ref["q"], atol=1e-6)
    # A chain of unit links: every link keeps its length.
    x, y = fam["q"][:, 0::2], fam["q"][:, 1::2]
    links = np.hypot(np.diff(np.c_[np.zeros(101), x]), np.diff(np.c_[np.zeros(101), y]))
    np.testing.assert_allclose(links, 1.0, atol=1e-7)


def ring_angles(N: int, t: np.ndarray, k=1.0, w=0.5, a=0.1) -> np.ndarray:
    """The ring in its N angles, derived by hand: V = k R^2 sum(1 - cos(th[i+1] - th[i])),
    T = R^2/2 sum(th_dot^2), so th_ddot[i] = k (sin(th[i+1] - th[i]) - sin(th[i] - th[i-1]))."""
    th0 = 2 * np.pi * np.arange(1, N + 1) / N

    def rhs(_, s):
        th, om = s[:N], s[N:]
        d = np.sin(np.roll(th, -1) - th)
        return np.r_[om, k * (d - np.roll(d, 1))]

    sol = solve_ivp(rhs, (t[0], t[-1]), np.r_[th0, w + a * np.sin(th0)], t_eval=t,
                    method="DOP853", rtol=1e-12, atol=1e-13)
    return sol.y[:N].T


@pytest.mark.parametrize("N", [3, 7])
def test_ring_moves_as_its_angle_equations(N, tmp_path):
    out = tmp_path / "ring.h5"
    cli_ok("run", RING, "--set", f"N={N}", "-o", out, "--quiet", *PYTHON)
    res = read_result(out)
    th = ring_angles(N, res["t"])
    # rtol 1e-10 over t = 10 (about one turn): a global error of a few 1e-7.
    np.testing.assert_allclose(res["q"][:, 0::2], np.cos(th), atol=2e-6)
    np.testing.assert_allclose(res["q"][:, 1::2], np.sin(th), atol=2e-6)
    L = res["invariants"]["angular_momentum"]
    assert np.max(np.abs(L - L[0])) < 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("spec", [CHAIN, RING], ids=["chain", "ring"])
def test_N_200_check_passes(spec):
    code, out = cli_code_out("check", spec, "--set", "N=200")
    assert code == 0, out
    assert "n = 400" in out and "m = 200" in out and "status        valid" in out


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
def test_warm_runs_are_kept_apart_per_N(tmp_path, fresh_library_cache):
    """--set N=... is part of the warm-run key: each N has its own, and a warm run of one
    writes that N's result."""
    for N in (2, 4):
        for name in ("cold", "warm"):
            cli_ok("run", CHAIN, "--set", f"N={N}", "-o", tmp_path / f"{name}{N}.h5",
                   "--quiet", "--t-end", "0.2")
        cold, hot = read_result(tmp_path / f"cold{N}.h5"), read_result(tmp_path / f"warm{N}.h5")
        assert hot["q"].shape[1] == 2 * N
        np.testing.assert_array_equal(cold["q"], hot["q"])
    keys = {warm.lookup(CHAIN, {"N": str(N)})[0] for N in (2, 4)}
    assert len(keys) == 2 and all(warm.lookup(CHAIN, {"N": str(N)})[1] is not None
                                  for N in (2, 4))


def test_sweep_over_N(tmp_path):
    folder = tmp_path / "sweep"
    code, out = cli_code_out("sweep", CHAIN, "--grid", "N=2:4:3", "-o", folder,
                             "--workers", "1", "--t-end", "0.2", "--quiet")
    assert code == 0, out
    sizes = sorted(read_result(f)["q"].shape[1] for f in folder.rglob("*.h5")
                   if f.name != "summary.h5")
    assert sizes == [4, 6, 8]


def test_result_rows_carry_the_family_names(tmp_path, fresh_library_cache):
    """The residual rows of a family's result are named as `check` and the errors name
    them (constraints.holonomic[i=2], the spec's index value, not the row's position): in
    the file's dimension scale and `names` attributes, on a cold and a warm run alike."""
    import h5py

    expected = FAMILY_ROWS
    for name in ("cold", "warm"):
        out = tmp_path / f"{name}.h5"
        cli_ok("run", CHAIN, "--set", "N=3", "-o", out, "--quiet", "--t-end", "0.2")
        with h5py.File(out, "r") as f:
            scale = [v.decode() if isinstance(v, bytes) else v
                     for v in f["holonomic_constraint"][()]]
            assert scale == expected, name
            assert list(f["residuals/holonomic"].attrs["names"]) == expected
            assert list(f["residuals/holonomic_rate"].attrs["names"]) == \
                [f"d/dt {row}" for row in expected]


def test_to_xarray_rows_carry_the_family_names():
    """The same names in the Python API's in-memory result (``to_xarray`` needs the
    optional `xarray` extra: skipped without it)."""
    pytest.importorskip("xarray")
    import cdyn

    rows = cdyn.run(CHAIN, overrides={"N": 3}, t_end=0.2,
                    backend="python").to_xarray()["holonomic_row"]
    assert list(rows.values) == FAMILY_ROWS
