"""The paper-figure batch: every figure of the paper reproduced by one `make figures`.

Each figure's quantitative claim is checked on the data it is drawn from (numbers, not
pixels): the runs and equilibria documents are made here with `cdyn run` / `cdyn
equilibria` through the CLI at reduced horizons, the figures are drawn with `cdyn plot`,
and the checks read the HDF5/JSON files and the measurements each PNG carries. The
expected values are the paper's (Udwadia & Bulatovic), derived independently of the
figure code where possible (closed forms, Eq. 145, the printed boundaries).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.figures import PLOTS
from cdyn.engine.figures._common import read_png_text
from tests.helpers import (
    FIGURE_SPECS,
    PAPER_SPECS,
    ROOT,
    cli_code_out,
    cli_ok,
    read_result,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

T_SHORT = 400.0  # Figs. 1-2 horizon in the default suite (the paper's is 2000 s)


def run(out: Path, spec: Path, *args) -> Path:
    cli_ok("run", spec, "-o", out, "--quiet", *args)
    return out


def equilibria(out: Path, spec: Path, *args) -> dict:
    cli_ok("equilibria", spec, "--json", "-o", out, *args)
    return json.loads(out.read_text())


def plot(name: str, out: Path, *inputs, options=()) -> dict:
    args = ["plot", name, *inputs, "-o", out]
    for opt in options:
        args += ["--option", opt]
    cli_ok(*args)
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    return json.loads(read_png_text(out)["cdyn"])


# --- Example 1: Figs. 1 and 2 -------------------------------------------------------------
@pytest.fixture(scope="module")
def ex01(tmp_path_factory):
    d = tmp_path_factory.mktemp("ex01")
    t_end = ("--t-end", T_SHORT)
    return {
        "reduced": run(d / "reduced.h5", FIGURE_SPECS / "fig01_ex01_reduced_eq24.yaml", *t_end),
        "tight": run(d / "tight.h5", FIGURE_SPECS / "fig01_ex01_reduced_eq24.yaml",
                     "--rtol", "3e-14", "--atol", "1e-16", *t_end),
        "standard": run(d / "std.h5", FIGURE_SPECS / "fig02_ex01_recovered.yaml", "--formulation",
                        "standard", *t_end),
        "cv": run(d / "cv.h5", FIGURE_SPECS / "fig02_ex01_recovered.yaml", "--formulation",
                  "constraint-velocity", *t_end),
        "dir": d,
    }


def _x1_tilde(data: dict) -> np.ndarray:
    """Eq. (22): x1 = q2**2/2 + g sin t, from a reduced run (g = 1)."""
    return data["q"][:, 0] ** 2 / 2 + data["params"]["g"] * np.sin(data["t"])


def test_fig01_reduced_equation_is_example1(ex01):
    red, cv = read_result(ex01["reduced"]), read_result(ex01["cv"])
    assert red["params"] == {"k1": 1.0, "k2": -1.0, "g": 1.0, "c2": 0.5, "c4": 0.5}
    assert red["solver"]["rtol"] == 2.5e-13 and red["solver"]["atol"] == 1e-14
    # Eq. (24) is the x2 row of Eq. (18) on the constraint: the same motion (Fig. 1 vs 2)
    np.testing.assert_array_equal(red["t"], cv["t"])
    assert np.max(np.abs(red["q"][:, 0] - cv["q"][:, 1])) < 1e-6
    # bounded oscillation between about -2.02 and 2.02 (Fig. 1a/b)
    assert 1.95 < np.max(np.abs(red["q"][:, 0])) < 2.1
    meta_a = plot("fig01a", ex01["dir"] / "fig01a.png", ex01["reduced"],
                  options=[f"window={T_SHORT - 20:g}:{T_SHORT:g}"])
    meta_b = plot("fig01b", ex01["dir"] / "fig01b.png", ex01["reduced"])
    assert meta_a["title"] == "Fig. 1(a)" and meta_a["measured"]["window"] == [380, 400]
    assert meta_b["measured"]["q2_abs_max"] == pytest.approx(np.max(np.abs(red["q"][:, 0])))
    assert "2.5e-13" in meta_a["sources"][0]


def test_fig02bc_standard_residual_far_above_tolerance_constraint_velocity_reduces_it(ex01):
    std, cv = read_result(ex01["standard"]), read_result(ex01["cv"])
    t = std["t"]
    phi_s, phi_c = np.abs(std["phi"][:, 0]), np.abs(cv["phi"][:, 0])
    rtol, atol = 2.5e-13, 1e-14
    # Fig. 2(b): grows with time and ends orders of magnitude above the tolerances
    assert phi_s[t <= 400].max() > 30 * rtol and phi_s[t <= 400].max() > 1e3 * atol
    assert phi_s[(t > 200) & (t <= 400)].max() > 2 * phi_s[t <= 200].max()
    # Fig. 2(c): constraint-velocity reduces it (measured ~36x [python] to ~110x at t = 400)
    ratio = phi_s.max() / phi_c.max()
    assert ratio > 10
    assert phi_c.max() < 20 * rtol
    meta_b = plot("fig02b", ex01["dir"] / "fig02b.png", ex01["standard"])
    meta_c = plot("fig02c", ex01["dir"] / "fig02c.png", ex01["cv"], ex01["standard"])
    assert meta_b["measured"]["max_abs"] == pytest.approx(phi_s.max())
    assert meta_c["measured"]["reduction_factor"] == pytest.approx(ratio)


def test_fig02ad_x1_error_against_reduced_benchmark(ex01):
    tight, paper_tol = read_result(ex01["tight"]), read_result(ex01["reduced"])
    std, cv = read_result(ex01["standard"]), read_result(ex01["cv"])
    bench = _x1_tilde(tight)
    err_a = np.abs(bench - std["q"][:, 0])
    err_d = np.abs(bench - cv["q_recovered"][:, 0])
    # x1-bar is x1 recomputed from phi = 0 with x2 held (Eq. 12)
    np.testing.assert_allclose(cv["q_recovered"][:, 0],
                               cv["q"][:, 1] ** 2 / 2 + np.sin(cv["t"]), rtol=0, atol=1e-13)
    # Fig. 2(a) grows; Fig. 2(d) is smaller (measured ~19x [python] to ~55x at t = 400)
    assert err_a.max() > 1e-10
    assert err_a.max() > 5 * err_d.max()
    # the paper-tolerance reduced run is itself only ~3e-9 accurate at t = 400
    assert np.max(np.abs(_x1_tilde(paper_tol) - bench)) < 1e-7
    inputs = (ex01["tight"], ex01["reduced"])
    meta_a = plot("fig02a", ex01["dir"] / "fig02a.png", *inputs, ex01["standard"])
    meta_d = plot("fig02d", ex01["dir"] / "fig02d.png", *inputs, ex01["cv"], ex01["standard"])
    assert meta_a["measured"]["x1_error_max_abs"] == pytest.approx(err_a.max())
    assert meta_d["measured"]["ratio_to_fig02a_max"] == pytest.approx(err_a.max() / err_d.max())
    assert meta_d["measured"]["benchmark_rtol"] == 3e-14


@pytest.mark.slow
def test_fig02_full_horizon(tmp_path):
    """The paper's 2000 s: residual ~100x [python backend] to ~800x lower with
    constraint-velocity, x1 error ~200x to ~1400x lower (the paper: ~three orders)."""
    spec = FIGURE_SPECS / "fig02_ex01_recovered.yaml"
    std = read_result(run(tmp_path / "std.h5", spec, "--formulation", "standard"))
    cv = read_result(run(tmp_path / "cv.h5", spec, "--formulation", "constraint-velocity"))
    tight = read_result(run(tmp_path / "tight.h5", FIGURE_SPECS / "fig01_ex01_reduced_eq24.yaml",
                            "--rtol", "3e-14", "--atol", "1e-16"))
    assert std["t"][-1] == 2000
    phi_s, phi_c = np.abs(std["phi"][:, 0]), np.abs(cv["phi"][:, 0])
    assert phi_s.max() > 1e3 * 2.5e-13
    assert phi_s.max() / phi_c.max() > 30
    bench = _x1_tilde(tight)
    assert np.abs(bench - std["q"][:, 0]).max() > 50 * np.abs(bench - cv["q_recovered"][:, 0]).max()


# --- Example 4A: Fig. 3 -------------------------------------------------------------------
def test_fig03_orbits_on_sigma_point_not_reached(tmp_path):
    spec = PAPER_SPECS / "ex04a_free_particle_nonholonomic.yaml"
    runs = [run(tmp_path / "o1.h5", spec, "--set", "p=1", "--set", "r=1", "--t-end", 6),
            run(tmp_path / "o2.h5", spec, "--set", "p=1", "--set", "r=-1", "--t-end", 6),
            run(tmp_path / "o3.h5", spec, "--set", "c=-6", "--set", "p=0", "--t-end", 12)]
    for path in runs[:2]:
        d = read_result(path)
        x, y, z = d["q"].T
        # Eq. (76) with (a, b, c) = 0: x (sqrt(1 + z**2) - 1) - y asinh z = 0
        assert np.max(np.abs(x * (np.sqrt(1 + z ** 2) - 1) - y * np.arcsinh(z))) < 1e-9
    meta = plot("fig03", tmp_path / "fig03.png", *runs)
    m = meta["measured"]
    assert (m["representative_orbits"], m["trivial_orbits"]) == (2, 1)
    assert m["max_distance_orbits_to_sigma"] < 1e-9
    # S2 = (-4, -5, -6): Eq. (76) is far from zero there and no orbit comes near it
    s2 = (-4.0, -5.0, -6.0)
    expected = s2[0] * (math.sqrt(37) - 1) - s2[1] * math.asinh(-6)
    assert m["point_eq76_residual"] == pytest.approx(expected)
    assert m["point_distance_to_sigma"] > 5 and m["closest_orbit_approach_to_point"] > 3


# --- Example 8A: Fig. 4 -------------------------------------------------------------------
@pytest.mark.parametrize("k1, k2, panel, unstable_at_origin", [(-1, 1, "(a)", False),
                                                               (1, -1, "(b)", True)])
def test_fig04_three_equilibria_with_verdict_colours(tmp_path, k1, k2, panel,
                                                     unstable_at_origin):
    spec = PAPER_SPECS / "ex08a_parabola_autonomous.yaml"
    ks = ["--set", f"k1={k1}", "--set", f"k2={k2}"]
    doc = equilibria(tmp_path / "eq.json", spec, *ks)
    runs = [run(tmp_path / f"r{i}.h5", spec, *ks, "--set", f"c2={c2}", "--set", "c4=0",
                "--t-end", 12) for i, c2 in enumerate((0.5, 1.7))]
    meta = plot("fig04", tmp_path / "fig04.png", tmp_path / "eq.json", *runs)
    m = meta["measured"]
    assert meta["title"] == f"Fig. 4{panel}"
    assert m["n_equilibria"] == 3 == len(doc["sets"])
    by_x2 = {round(e["x2"], 6): e for e in m["equilibria"]}
    assert set(by_x2) == {0.0, round(-math.sqrt(2), 6), round(math.sqrt(2), 6)}
    for x2, e in by_x2.items():
        paper_unstable = (x2 == 0.0) == unstable_at_origin
        # By hand: V = (k1 x1^2 + k2 x2^2)/2 on x1 = x2^2/2 is k1 x2^4/8 + k2 x2^2/2, with
        # second derivative 3 k1 x2^2/2 + k2 (k2 at the origin, -2 k2 at x2^2 = -2 k2/k1):
        # positive exactly at the points the paper calls stable.
        assert (3 * k1 * x2 ** 2 / 2 + k2 > 0) == (not paper_unstable)
        # The fill follows the Main Result: undecided (orange) at the stable ones.
        assert e["colour"] == ("tab:red" if paper_unstable else "tab:orange")
        # The stable ones: undecided by the Main Result, proved conditionally stable by
        # Lagrange-Dirichlet (green rim; the document's verdict says so, with its proof).
        assert e["lagrange_dirichlet_stable"] == (not paper_unstable)
        assert e["verdict"] == ("conditionally unstable" if paper_unstable
                                else "conditionally stable")
    by_x2_doc = {round(s["point"]["x2"], 6): s for s in doc["sets"]}
    assert set(by_x2_doc) == set(by_x2)
    for x2, s in by_x2_doc.items():
        paper_unstable = (x2 == 0.0) == unstable_at_origin
        assert s["verdict"] == by_x2[x2]["verdict"]
        assert s["main_result"] == ("conditionally unstable" if paper_unstable
                                    else "inconclusive")
        assert s["proof"] == ("linearisation (Main Result)" if paper_unstable
                              else "Lagrange-Dirichlet")
    # the unstable points sit at x2 = +-sqrt(-2 k2/k1), x1 = -k2/k1 (or at the origin)
    for e in doc["sets"]:
        x1, x2 = e["point"]["x1"], e["point"]["x2"]
        assert x1 == pytest.approx(x2 ** 2 / 2, abs=1e-12)


def test_fig04_reads_the_lagrange_dirichlet_field_never_the_reason_text(tmp_path):
    # Fig. 4(b): the points x2 = +-sqrt(2) are undecided by the Main Result and proved
    # stable by Lagrange-Dirichlet (green rim). The figure must follow the document's
    # structured `lagrange_dirichlet` field alone.
    spec = PAPER_SPECS / "ex08a_parabola_autonomous.yaml"
    ks = ["--set", "k1=1", "--set", "k2=-1"]
    doc = equilibria(tmp_path / "eq.json", spec, *ks)
    runs = [run(tmp_path / "r.h5", spec, *ks, "--set", "c2=0.5", "--set", "c4=0",
                "--t-end", 2)]

    def markers(name: str, document: dict) -> dict:
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(document))
        m = plot("fig04", tmp_path / f"{name}.png", path, *runs)["measured"]
        return {round(e["x2"], 6): (e["colour"], e["lagrange_dirichlet_stable"])
                for e in m["equilibria"]}

    as_written = markers("as_written", doc)
    assert sorted(ld for _, ld in as_written.values()) == [False, True, True]

    def edited(edit) -> dict:
        out = json.loads(json.dumps(doc))
        for s in out["sets"]:
            edit(s)
        return out

    def drop_sentence(s):  # the reason without any Lagrange-Dirichlet sentence
        s["reason"] = s["reason"].split("; Lagrange-Dirichlet")[0]

    def claim_stable_in_prose(s):  # the reason says stable, the field says nothing
        s["reason"] += ("; Lagrange-Dirichlet: V has a strict minimum on the constraint "
                        "manifold (restricted Hessian eigenvalues 1): stable")
        s["lagrange_dirichlet"] = {**s["lagrange_dirichlet"], "conclusion": None}

    def old_document(s):  # written before the field existed: the test counts as absent
        del s["lagrange_dirichlet"]

    assert markers("no_sentence", edited(drop_sentence)) == as_written
    no_ld = {x2: (colour, False) for x2, (colour, _) in as_written.items()}
    assert markers("prose_only", edited(claim_stable_in_prose)) == no_ld
    assert markers("old", edited(old_document)) == no_ld


# --- Example 8B: Figs. 5-9 ----------------------------------------------------------------
def _plane(d: dict, theta0: float, rho: float, k: float, k1: float):
    q2, q3 = d["q"][:, 1], d["q"][:, 2]
    v2, v3 = d["q_dot"][:, 1], d["q_dot"][:, 2]
    s = q2 * math.cos(theta0) + q3 * math.sin(theta0)
    sd = v2 * math.cos(theta0) + v3 * math.sin(theta0)
    h = (1 + s ** 2) * sd ** 2 / 2 + s ** 2 / 2 * (k + k1 * s ** 2 / 4)  # Eq. (145)
    return s - rho, sd, h


@pytest.fixture(scope="module")
def ex08b_stable(tmp_path_factory):
    d = tmp_path_factory.mktemp("ex08b_stable")
    spec = FIGURE_SPECS / "fig05_ex08b_plane_stable_ring.yaml"
    out = {"dir": d, "eq": d / "eq.json"}
    equilibria(out["eq"], spec)
    out["hom_r"] = run(d / "hom_r.h5", spec, "--set", "s0=1e-6", "--set", "v0=2e-6",
                       "--t-end", 18)
    out["hom_l"] = run(d / "hom_l.h5", spec, "--set", "s0=-1e-6", "--set", "v0=-2e-6",
                       "--t-end", 18)
    out["inside"] = run(d / "in.h5", spec, "--set", "s0=2.4", "--t-end", 8)
    return out


def test_fig05_homoclinic_loops_on_level_zero(ex08b_stable):
    rho, k, k1 = 2.0, -4.0, 2.0
    theta0 = math.pi / 6
    xr, _, hr = _plane(read_result(ex08b_stable["hom_r"]), theta0, rho, k, k1)
    xl, _, hl = _plane(read_result(ex08b_stable["hom_l"]), theta0, rho, k, k1)
    # Eq. (145): h = 0 along the plotted homoclinic orbits
    assert max(np.max(np.abs(hr)), np.max(np.abs(hl))) < 1e-8
    # right loop -rho < x <= (sqrt 2 - 1) rho, left loop -(sqrt 2 + 1) rho < x <= -rho
    assert xr.max() == pytest.approx((math.sqrt(2) - 1) * rho, abs=1e-4)
    assert xr.min() > -rho and xr.min() < -rho + 1e-4
    assert xl.min() == pytest.approx(-(math.sqrt(2) + 1) * rho, abs=1e-4)
    assert xl.max() < -rho
    meta = plot("fig05", ex08b_stable["dir"] / "fig05.png", ex08b_stable["eq"],
                ex08b_stable["hom_r"], ex08b_stable["hom_l"], ex08b_stable["inside"])
    m = meta["measured"]
    assert m["h_star"] == 0 and m["critical_orbits_max_abs_h_minus_hstar"] < 1e-8
    assert m["right_loop_x_range"][1] == pytest.approx((math.sqrt(2) - 1) * rho, abs=1e-4)
    assert m["left_loop_x_range"][0] == pytest.approx(-(math.sqrt(2) + 1) * rho, abs=1e-4)
    assert m["origin_verdict"] == "conditionally unstable" and m["origin_x"] == -rho
    assert sorted(m["ring_x"]) == pytest.approx([-2 * rho, 0.0])
    assert m["orbit_classes"] == {"homoclinic orbits (h = 0)": 2, "periodic orbits (h < 0)": 1}


def test_fig06_fig07_orbits_near_ring(ex08b_stable, tmp_path):
    near = run(tmp_path / "near.h5", PAPER_SPECS / "ex08b_paraboloid_ring.yaml")
    spiral = run(tmp_path / "spiral.h5", PAPER_SPECS / "ex08b_paraboloid_ring.yaml", "--set",
                 "eps2=0.02")
    meta6 = plot("fig06", tmp_path / "fig06.png", ex08b_stable["eq"], near,
                 ex08b_stable["hom_r"])
    rows = {row["kind"].split(",")[0]: row for row in meta6["measured"]["orbits"]}
    assert rows["orbit near the ring"]["t_end"] == 16  # the paper's horizon
    # theta0 = pi/6, eps1 = 0.2: stays in its plane near the ring (periodic, Fig. 6)
    assert abs(rows["orbit near the ring"]["swept_angle_deg"]) < 1e-9
    assert rows["orbit near the ring"]["x_range"][1] == pytest.approx(0.2, abs=1e-9)
    assert abs(rows["homoclinic (h = 0)"]["h0"]) < 1e-10
    meta7 = plot("fig07", tmp_path / "fig07.png", ex08b_stable["eq"], spiral, near)
    m7 = meta7["measured"]
    # eps2 = 0.02: it moves along the ring within 16 s while x stays small (Fig. 7)
    assert abs(m7["spiral_swept_angle_deg"]) > 2
    assert max(abs(v) for v in m7["spiral_x_range"]) < 0.3


def test_fig08_fig09_heteroclinic_orbits(tmp_path):
    spec = FIGURE_SPECS / "fig08_ex08b_plane_unstable_ring.yaml"
    rho, k, k1 = 2.0, 4.0, -2.0
    lam = math.sqrt(-k1) * rho / math.sqrt(1 + rho ** 2)
    eq = tmp_path / "eq.json"
    equilibria(eq, spec)
    lo = run(tmp_path / "lo.h5", spec, "--set", "s0=2-1e-6", "--set", f"v0=-{lam}*1e-6",
             "--t-end", 24)
    up = run(tmp_path / "up.h5", spec, "--set", "s0=-2+1e-6", "--set", f"v0={lam}*1e-6",
             "--t-end", 24)
    per = run(tmp_path / "per.h5", spec, "--set", "s0=1", "--t-end", 8)
    h_star = -k ** 2 / (2 * k1)
    assert h_star == 4
    for path in (lo, up):
        x, _, h = _plane(read_result(path), math.pi / 6, rho, k, k1)
        assert np.max(np.abs(h - h_star)) < 1e-8
        assert x.min() == pytest.approx(-2 * rho, abs=1e-3) and x.max() == pytest.approx(
            0.0, abs=1e-3)
    meta8 = plot("fig08", tmp_path / "fig08.png", eq, lo, up, per)
    m8 = meta8["measured"]
    assert m8["h_star"] == pytest.approx(h_star) == m8["predicted_h_star"]
    assert m8["ring_verdict"] == "conditionally unstable"
    assert m8["heteroclinic_x_range"] == pytest.approx([-2 * rho, 0.0], abs=1e-3)
    assert m8["orbit_classes"] == {"heteroclinic orbits (h = 4)": 2, "periodic orbits (h < 4)": 1}
    meta9 = plot("fig09", tmp_path / "fig09.png", eq, per, lo, up)
    assert meta9["measured"]["orbit_classes"] == {"periodic, theta0 = 30 deg": 1,
                                                  "heteroclinic (h = h* = 4)": 2}


# --- Examples 11 and 12: Figs. 10 and 11 --------------------------------------------------
def test_fig10_boundaries_and_points_a_b(tmp_path):
    doc = equilibria(tmp_path / "eq.json", PAPER_SPECS / "ex11_nonholonomic.yaml")
    line = next(s for s in doc["sets"] if s["parameters"] == ["y"])
    b = 8 * (1 + math.sqrt(1 + 1 / 56))
    assert b == pytest.approx(16.0711, abs=1e-4)
    regions = [(r["from"], r["to"], r["verdict"]) for r in line["regions"]]
    assert [r[2] for r in regions] == ["conditionally unstable", "inconclusive",
                                       "conditionally unstable"]
    assert regions[0][1] == pytest.approx(0.0, abs=1e-9)
    assert regions[1][0] == pytest.approx(0.0, abs=1e-9)
    assert regions[1][1] == pytest.approx(b, rel=1e-9) == regions[2][0]
    meta = plot("fig10", tmp_path / "fig10.png", tmp_path / "eq.json")
    m = meta["measured"]
    assert m["a"] == pytest.approx([0.0, 1 / 8], abs=1e-12)  # point a: on the z-axis, 1/8
    assert m["b"][0] == pytest.approx(b, rel=1e-9)
    assert m["b"][1] == pytest.approx(1 / 8 - 7 * b / 4, rel=1e-9)
    assert m["y_intercept"] == pytest.approx(1 / 14, abs=1e-12)
    assert m["z_intercept"] == pytest.approx(1 / 8, abs=1e-12)
    # the z-axis: cdyn's Main Result cannot decide it (lam**6); the paper calls it unstable
    assert m["z_axis_verdict"] == "inconclusive"


def test_fig11_nine_lines_and_nine_unconstrained_equilibria(tmp_path):
    con = equilibria(tmp_path / "con.json", PAPER_SPECS / "ex12_nine_lines.yaml")
    unc = equilibria(tmp_path / "unc.json", FIGURE_SPECS / "fig11_ex12_unconstrained.yaml")
    assert (con["m"], unc["m"]) == (1, 0)
    meta = plot("fig11", tmp_path / "fig11.png", tmp_path / "con.json", tmp_path / "unc.json")
    m = meta["measured"]
    assert m["n_lines"] == 9 and m["n_unconstrained_equilibria"] == 9
    assert m["lines_through_unconstrained_equilibria"] == 9
    k1, k2, k3, c1, c3 = 1.0, 1.0, 4.0, 0.5, 1.0  # specs/paper/ex12_nine_lines.yaml
    roots = {0.0, math.sqrt(k1), -math.sqrt(k1)}, {0.0, math.sqrt(k3), -math.sqrt(k3)}
    assert {(r["x1"], r["x3"]) for r in m["lines"]} == {(a, b) for a in roots[0]
                                                        for b in roots[1]}
    for p in m["unconstrained_equilibria"]:  # Eq. (186): x2 = x1 x3 / k2
        assert p["x2"] == pytest.approx(p["x1"] * p["x3"] / k2, abs=1e-12)
    # the only stable stretch: the x2-axis line on (-c3/k2, c1/k2); only the origin is a
    # stable unconstrained equilibrium
    assert m["stable_stretches"] == [pytest.approx(
        {"x1": 0.0, "x3": 0.0, "x2_from": -c3 / k2, "x2_to": c1 / k2})]
    assert [(p["x1"], p["x2"], p["x3"]) for p in m["stable_unconstrained"]] == [(0, 0, 0)]


# --- the index, errors, atomic writes, the Makefile ---------------------------------------
def test_index_lists_figures_with_specs_and_claims(tmp_path):
    doc = tmp_path / "eq.json"
    equilibria(doc, PAPER_SPECS / "ex11_nonholonomic.yaml")
    png = tmp_path / "fig10_ex11_equilibrium_stability.png"
    plot("fig10", png, doc)
    out = tmp_path / "index.md"
    cli_ok("plot", "index", png, "-o", out)
    text = out.read_text()
    assert "fig10_ex11_equilibrium_stability.png" in text
    assert "specs/paper/ex11_nonholonomic.yaml" in text
    assert "Paper's claim" in text and "16.071" in text


def test_plot_errors_are_one_line_usage_errors(tmp_path):
    doc = tmp_path / "eq.json"
    equilibria(doc, PAPER_SPECS / "ex11_nonholonomic.yaml")
    cases = [
        (["plot", "nope", doc, "-o", tmp_path / "x.png"], "unknown plot"),
        (["plot", "fig10", tmp_path / "missing.json", "-o", tmp_path / "x.png"],
         "does not exist"),
        (["plot", "fig10", doc, "-o", tmp_path / "x.jpg"], "expected a .png"),
        (["plot", "fig10", doc, "-o", tmp_path / "x.png", "--option", "bad=1"],
         "unknown option"),
        (["plot", "fig11", doc, "-o", tmp_path / "x.png"], "expected 2"),
        (["plot", "fig02b", doc, "-o", tmp_path / "x.png"], "expected 1 run result"),
        (["plot", "index", doc, "-o", tmp_path / "i.md"], "not a PNG"),
    ]
    not_json = tmp_path / "bad.json"
    not_json.write_text("{")
    cases.append((["plot", "fig10", not_json, "-o", tmp_path / "x.png"], "not a JSON"))
    for args, text in cases:
        code, output = cli_code_out(*args)
        assert code == 2, (args, output)
        lines = [ln for ln in output.strip().splitlines() if ln]
        assert len(lines) == 1 and text in lines[0], (args, output)
    assert not list(tmp_path.glob("*.png"))


def test_png_written_atomically_and_replaced(tmp_path):
    doc = tmp_path / "eq.json"
    equilibria(doc, PAPER_SPECS / "ex11_nonholonomic.yaml")
    png = tmp_path / "out" / "fig10.png"
    png.parent.mkdir()
    png.write_bytes(b"old")
    plot("fig10", png, doc)
    assert sorted(p.name for p in png.parent.iterdir()) == ["fig10.png"]  # no temporaries
    assert len(png.read_bytes()) > 10_000


def test_every_plot_documents_itself():
    assert set(PLOTS) == {"fig01a", "fig01b", "fig02a", "fig02b", "fig02c", "fig02d", "fig03",
                          "fig04", "fig05", "fig06", "fig07", "fig08", "fig09", "fig10",
                          "fig11", "index", "stability-map"}
    for fn in PLOTS.values():
        assert fn.__doc__ and fn.__doc__.strip().splitlines()[0]


EXPECTED_PNGS = {
    "fig01a_q2_time_history", "fig01b_phase_portrait", "fig02a_x1_error_standard",
    "fig02b_standard_residual", "fig02c_constraint_velocity_residual",
    "fig02d_x1_error_recovered", "fig03_twisted_surface", "fig04a_phase_portrait_k1m1_k2p1",
    "fig04b_phase_portrait_k1p1_k2m1", "fig05_homoclinic_orbits",
    "fig06_orbits_near_ring_and_origin", "fig07_spiral_orbit", "fig08_heteroclinic_orbits",
    "fig09_heteroclinic_structure", "fig10_ex11_equilibrium_stability",
    "fig11_ex12_nine_lines"}


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_makefile_figures_targets_dry_run(tmp_path):
    figdir = tmp_path / "figs"
    out = subprocess.run(["make", "-n", "figures", f"FIGDIR={figdir}", "FIG_T1=200",
                          "FIG1_WINDOW=180:200"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    pngs = {Path(w).stem for w in out.split() if w.endswith(".png") and str(figdir) in w}
    assert EXPECTED_PNGS <= pngs
    assert f"{figdir}/index.md" in out
    assert "--t-end 200" in out and "window=180:200" in out
    runs = [ln for ln in out.splitlines() if " run " in ln and str(figdir) in ln]
    assert all(f"{figdir}/data/" in ln for ln in runs) and len(runs) > 40
    # each job's command line is kept for the next make; nothing outside FIGDIR
    assert (figdir / "data" / "fig10_ex11_equilibria.cmd").is_file()


@pytest.mark.parametrize("spec", sorted(FIGURE_SPECS.glob("*.yaml")), ids=lambda p: p.stem)
def test_figure_specs_are_valid(spec):
    assert spec.stem.split("_")[0] in {"fig01", "fig02", "fig05", "fig08", "fig11"}
    assert "autonomous" in cli_ok("check", spec)
