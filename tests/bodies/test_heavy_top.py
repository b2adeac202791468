"""The heavy symmetric top of specs/bodies (a unit quaternion) against the Euler-angle spec
of specs/lagrangian, and upright (where Euler angles are singular) against Euler's
equations about the fixed point with quaternion kinematics, integrated here."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cdyn

SPECS = Path(__file__).resolve().parents[2] / "specs"
BODIES = SPECS / "bodies" / "heavy_top.yaml"
EULER = SPECS / "lagrangian" / "heavy_top_euler.yaml"
#: The top of both specs: I1 about the fixed point, I3, m, g, l.
I1, I3, M, G, L = 1.0, 0.4, 1.0, 9.81, 0.3


def symmetry_axis(p):
    """Third column of R(p) (the body z axis in the world frame), p of shape (N, 4)."""
    p = p / np.linalg.norm(p, axis=1)[:, None]
    p0, p1, p2, p3 = p.T
    return np.c_[2 * (p1 * p3 + p0 * p2), 2 * (p2 * p3 - p0 * p1),
                 p0**2 - p1**2 - p2**2 + p3**2]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("top")
    return (cdyn.run(BODIES, output=out / "bodies.h5"), cdyn.run(EULER), out / "bodies.h5")


def test_agrees_with_the_euler_angle_spec_over_ten_seconds(runs):
    quat, euler, _ = runs
    assert quat.status == euler.status == "ok"
    np.testing.assert_allclose(quat.t, euler.t)
    assert quat.t[-1] == pytest.approx(10.0)
    th, ph, ps = euler.q.T
    expected = np.c_[np.sin(th) * np.sin(ph), -np.sin(th) * np.cos(ph), np.cos(th)]
    assert np.abs(symmetry_axis(quat.q) - expected).max() < 1e-8


def test_euler_angles_dataset_recovers_the_spec_angles(runs):
    _, euler, path = runs
    with h5py.File(path) as f:
        angles = f["bodies/top/euler_angles"][:]
        assert f["bodies/top/quaternion"].shape == (len(euler.t), 4)
        assert f["bodies/top/omega_body"].shape == (len(euler.t), 3)
    # the Euler-angle spec starts at ph = ps = 0, as the quaternion spec does; its
    # coordinates are (th, ph, ps), the dataset's columns (phi, theta, psi)
    assert np.abs(angles - euler.q[:, [1, 0, 2]]).max() < 1e-8


def test_conserves_energy_and_both_momenta(runs):
    quat, euler, _ = runs
    for name in ("energy", "p_ph", "p_ps"):
        values = quat.invariants[name]
        assert np.abs(values - values[0]).max() < 1e-9 * max(1.0, abs(values[0]))
        # the same values as the Euler-angle spec's expressions (the same state)
        assert values[0] == pytest.approx(euler.invariants[name][0], rel=1e-12)


def _euler_reference(omega0, t_eval):
    """Euler's equations about the fixed point, J_O w' + w x J_O w = r_c x (R^T m g),
    with p' = p (x) (0, w) / 2, from the identity orientation (upright)."""
    J = np.array([I1, I1, I3])

    def rhs(_, y):
        p, w = y[:4] / np.linalg.norm(y[:4]), y[4:]
        p0, p1, p2, p3 = p
        # gravity in the body frame: R^T (0, 0, -m g); R^T's third column is R's third row
        down = -M * G * np.array([2 * (p1 * p3 - p0 * p2), 2 * (p2 * p3 + p0 * p1),
                                  p0**2 - p1**2 - p2**2 + p3**2])
        torque = np.cross([0.0, 0.0, L], down)
        w_dot = (torque - np.cross(w, J * w)) / J
        p_dot = 0.5 * np.array([-p1 * w[0] - p2 * w[1] - p3 * w[2],
                                p0 * w[0] + p2 * w[2] - p3 * w[1],
                                p0 * w[1] + p3 * w[0] - p1 * w[2],
                                p0 * w[2] + p1 * w[1] - p2 * w[0]])
        return np.r_[p_dot, w_dot]

    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), np.r_[1.0, 0, 0, 0, omega0],
                    method="DOP853", rtol=1e-13, atol=1e-14, t_eval=t_eval)
    return sol.y[:4].T, sol.y[4:].T


def test_upright_start_against_eulers_equations(tmp_path):
    # th0 = 0 is where the Euler-angle spec's M is singular; here a start like any other:
    # spin 12 about the axis plus a small transverse angular velocity.
    omega0 = np.array([0.3, -0.1, 12.0])
    text = BODIES.read_text().replace(
        "      orientation: {euler: [0, th0, 0]}\n      euler_rates: [ph_dot0, 0, ps_dot0]",
        f"      omega_body: [{omega0[0]}, {omega0[1]}, {omega0[2]}]")
    assert "omega_body" in text
    spec = tmp_path / "upright.yaml"
    spec.write_text(text.replace("t_end: 10", "t_end: 5"))
    # (th0, ph_dot0, ps_dot0 are left unused: the start is given as omega_body)
    result = cdyn.run(spec, output=tmp_path / "upright.h5", warn=lambda line: None)
    assert result.status == "ok"
    p_ref, w_ref = _euler_reference(omega0, result.t)
    assert np.abs(symmetry_axis(result.q) - symmetry_axis(p_ref)).max() < 1e-8
    with h5py.File(tmp_path / "upright.h5") as f:
        omega_body = f["bodies/top/omega_body"][:]
    assert np.abs(omega_body - w_ref).max() < 1e-7 * np.abs(w_ref).max()
