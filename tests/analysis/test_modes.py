"""Modes at equilibria (``cdyn modes``): eigenvalues, natural frequencies, damping ratios
and shapes against closed forms derived by hand here.

- Two masses m on springs k (wall-mass-mass), each with a damper c to ground: M = m I,
  K = k [[2, -1], [-1, 1]], C = c I, so each undamped mode of K (omega^2 = k/m (3 -+ sqrt5)/2,
  shapes (1, (1 +- sqrt5)/2)) keeps its shape and gets lambda^2 + (c/m) lambda + omega^2 = 0:
  |lambda| = omega, zeta = c / (2 m omega).
- The double pendulum in Cartesian coordinates (unit masses and rods, two holonomic
  constraints): omega^2 = g (2 -+ sqrt2) hanging down; 2m = 4 zero roots from the
  constraints; shapes on the constraints' tangent space (x1 / x2 = 1 / (1 + sqrt2) for the
  slow mode).
- The bead on a spinning hoop (T = m R^2 (th_dot^2 + w^2 sin^2 th) / 2, V = -m g R cos th,
  D = c R^2 th_dot^2 / 2): th'' + (c/m) th' + (g/R - w^2) th = 0 at the bottom, and
  omega^2 = w^2 sin^2 th* at the side equilibria cos th* = g / (R w^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdyn.engine.analysis.modes_report import format_table, modes_document
from cdyn.engine.errors import UsageError
from cdyn.engine.spec.document import load_spec_text
from tests.cases import DOUBLE_PENDULUM_CARTESIAN

TWO_MASSES = """
cdyn: 1
name: two_masses
coordinates: [x1, x2]
parameters: {k: 2, c: 0.1, m: 1.5}
mass: [[m, 0], [0, m]]
forces: [-k*x1 + k*(x2 - x1) - c*x1_dot, -k*(x2 - x1) - c*x2_dot]
initial: {q: {x1: 0.1, x2: 0}, q_dot: {x1: 0, x2: 0}}
"""


HOOP = """
cdyn: 1
name: hoop
coordinates: [th]
parameters: {m: 1, R: 1, g: 9.81, w: 4, c: 0.05}
kinetic_energy: m*R**2*(th_dot**2 + w**2*sin(th)**2)/2
potential: -m*g*R*cos(th)
dissipation: c*R**2*th_dot**2/2
initial: {q: {th: 0.1}, q_dot: {th: 0}}
equilibria: {bounds: {th: [-3, 3]}}
"""

#: Frequencies and damping ratios from closed forms agree to this (50-digit roots).
REL = 1e-12


def _doc(text, at=None):
    return modes_document(load_spec_text(text, "<test>"), at)


def _at(doc, **q):
    for e in doc["equilibria"]:
        if all(abs(e["q"][k] - v) < 1e-9 for k, v in q.items()):
            return e
    raise AssertionError(f"no equilibrium at {q}: {[e['q'] for e in doc['equilibria']]}")


def test_damped_two_mass_chain_frequencies_damping_ratios_and_shapes():
    k, c, m = 2.0, 0.1, 1.5
    doc = _doc(TWO_MASSES)
    (eq,) = doc["equilibria"]
    slow, fast = eq["modes"]
    for mode, sign in ((slow, -1), (fast, +1)):
        omega = math.sqrt(k / m * (3 + sign * math.sqrt(5)) / 2)
        assert mode["frequency"] == pytest.approx(omega, rel=REL)
        assert mode["damping_ratio"] == pytest.approx(c / (2 * m * omega), rel=REL)
        re, im = mode["eigenvalue"]
        assert re == pytest.approx(-c / (2 * m), rel=REL)
        assert im == pytest.approx(math.sqrt(omega**2 - (c / (2 * m))**2), rel=REL)
        assert mode["damped_frequency"] == pytest.approx(im, rel=REL)
        # K's eigenvector (1, (1 - sign sqrt5)/2... ): x2/x1 = 2 - omega^2 m / k
        ratio = 2 - omega**2 * m / k
        shape = np.array([mode["shape"]["x1"], mode["shape"]["x2"]])
        expected = np.array([1.0, ratio]) / max(1.0, abs(ratio))
        assert np.max(np.abs(shape - expected)) < 1e-9
        assert max(abs(shape)) == pytest.approx(1.0) and shape[0] > 0
    assert eq["zero_roots"]["count"] == 0
    assert len(eq["eigenvalues"]) == 4


def test_double_pendulum_modes_lie_on_the_constraints_tangent_space():
    g = 9.81
    doc = _doc(DOUBLE_PENDULUM_CARTESIAN)
    down = _at(doc, x1=0, y1=-1, x2=0, y2=-2)
    slow, fast = down["modes"]
    assert slow["frequency"] == pytest.approx(math.sqrt(g * (2 - math.sqrt(2))), rel=REL)
    assert fast["frequency"] == pytest.approx(math.sqrt(g * (2 + math.sqrt(2))), rel=REL)
    for mode in (slow, fast):
        assert mode["damping_ratio"] == 0.0 and mode["eigenvalue"][0] == 0.0
        assert mode["tangency"] < 1e-12
        # hanging straight down, the rods are vertical: the modes move x only
        assert mode["shape"]["y1"] == 0.0 and mode["shape"]["y2"] == 0.0
    # theta2 = sqrt2 theta1 in the slow mode: x1 = theta1, x2 = theta1 + theta2
    assert slow["shape"]["x1"] == pytest.approx(1 / (1 + math.sqrt(2)), rel=1e-9)
    assert slow["shape"]["x2"] == pytest.approx(1.0)
    zeros = down["zero_roots"]
    assert zeros["count"] == 4  # 2m
    assert {d["kind"] for d in zeros["directions"]} == {"constraint"}


def test_spinning_hoop_bottom_and_side_equilibria():
    m, R, g, w, c = 1.0, 1.0, 9.81, 4.0, 0.05
    doc = _doc(HOOP)
    bottom = _at(doc, th=0.0)
    # lambda^2 + (c/m) lambda + (g/R - w^2) = 0: two real roots, one positive
    disc = math.sqrt((c / m) ** 2 - 4 * (g / R - w**2))
    roots = sorted([(-c / m + disc) / 2, (-c / m - disc) / 2])
    got = sorted(mode["eigenvalue"][0] for mode in bottom["modes"])
    assert got == pytest.approx(roots, rel=REL)
    assert all(mode["kind"] == "real" and mode["damping_ratio"] is None
               for mode in bottom["modes"])
    side = _at(doc, th=math.acos(g / (R * w**2)))
    (mode,) = side["modes"]
    omega = w * math.sqrt(1 - (g / (R * w**2)) ** 2)
    assert mode["frequency"] == pytest.approx(omega, rel=REL)
    assert mode["damping_ratio"] == pytest.approx(c / (2 * m * omega), rel=REL)


def test_a_continuum_is_sampled_and_its_direction_labelled():
    """Example 9B's line of equilibria x = z = 0 (every y): modes at a sample point, the
    zero root's direction along the line."""
    from cdyn.engine.spec.document import load_spec
    from tests.helpers import PAPER_SPECS

    doc = modes_document(load_spec(PAPER_SPECS / "ex09b_damped_linear.yaml"))
    (eq,) = doc["equilibria"]
    assert eq["set_kind"] == "continuum"
    kinds = [d for d in eq["zero_roots"]["directions"] if d["kind"] == "continuum"]
    assert kinds and kinds[0]["shape"] == {"x": 0.0, "y": 1.0, "z": 0.0}
    assert any("sample point" in note for note in doc["notes"])
    # the characteristic polynomial's nonzero factors (2 l^2 + l + 2)(5 l^2 + 2 l + 10):
    # |lambda| = 1 and sqrt(2)
    assert [m_["frequency"] for m_ in eq["modes"]] == pytest.approx([1.0, math.sqrt(2)],
                                                                   rel=REL)


def test_at_a_point_and_refusals():
    doc = _doc(HOOP, at="th=0")
    assert len(doc["equilibria"]) == 1 and doc["equilibria"][0]["q"] == {"th": 0.0}
    with pytest.raises(UsageError, match="not an equilibrium"):
        _doc(HOOP, at="th=0.3")
    with pytest.raises(UsageError, match="missing x2"):
        _doc(TWO_MASSES, at="x1=0")
    with pytest.raises(UsageError, match="NAME=VALUE"):
        _doc(TWO_MASSES, at="q=0")


def test_table_and_files(tmp_path):
    import h5py

    from cdyn.engine.analysis.modes_report import write

    spec = load_spec_text(TWO_MASSES, "<test>")
    doc = modes_document(spec)
    text = format_table(doc)
    assert "frequency" in text and "±" in text
    write(doc, tmp_path / "m.h5", spec)
    write(doc, tmp_path / "m.json", spec)
    with h5py.File(tmp_path / "m.h5") as f:
        assert f.attrs["format"] == "cdyn.modes"
        freq = f["equilibria/0/frequency"][()]
        assert freq == pytest.approx([m_["frequency"] for m_ in doc["equilibria"][0]["modes"]])
        assert f["equilibria/0/shape"].shape == (2, 2)
    import json

    assert json.loads((tmp_path / "m.json").read_text()) == json.loads(json.dumps(doc))


def test_cdyn_modes_command_and_python_api(tmp_path):
    """``cdyn modes SPEC --json`` prints the document whose names the docs give, ``-o``
    writes it, and ``cdyn.modes`` returns the same."""
    import json

    import cdyn
    from tests.helpers import cli_code_out, write_spec

    spec = write_spec(tmp_path, TWO_MASSES, "two.yaml")
    code, text = cli_code_out("modes", spec, "--json", "-o", tmp_path / "m.json")
    assert code == 0, text
    doc = json.loads(text)
    (eq,) = doc["equilibria"]
    assert set(eq["q"]) == {"x1", "x2"}
    for mode in eq["modes"]:
        assert {"eigenvalue", "frequency", "damped_frequency", "damping_ratio",
                "shape"} <= set(mode)
    assert json.loads((tmp_path / "m.json").read_text()) == doc
    api = cdyn.modes(spec)
    assert api.document == doc
    code, text = cli_code_out("modes", spec)
    assert code == 0 and "frequency" in text
    code, text = cli_code_out("modes", spec, "--at", "x1=1,x2=0")
    assert code == 2 and "not an equilibrium" in text
