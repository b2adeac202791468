"""The torque-free asymmetric body of specs/bodies (I1 < I2 < I3) against the Jacobi
elliptic closed form of Euler's equations, and the tennis-racket effect."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.special import ellipj, ellipk, ellipkinc

import cdyn

SPEC = Path(__file__).resolve().parents[2] / "specs" / "bodies" / "torque_free.yaml"
#: The spec's principal moments.
I = np.array([1.0, 2.0, 3.0])


def closed_form(w0, t):
    """omega_b(t) for I1 < I2 < I3 and L^2 > 2 T I2 (the motion about the largest axis),
    from w0 = omega_b(0) with w1 > 0, w3 > 0 (Landau & Lifshitz, Mechanics, section 37):
    w1 = A cn, w2 = B sn, w3 = C dn of tau = rate (t + t0), with tau(0) where
    sn = w2(0) / B on the branch where w2 grows (w2' = (I3 - I1) w3 w1 / I2 > 0)."""
    I1, I2, I3 = I
    E2 = np.sum(I * w0**2)  # 2 T
    L2 = np.sum((I * w0) ** 2)
    assert L2 > E2 * I2
    A = np.sqrt((E2 * I3 - L2) / (I1 * (I3 - I1)))
    B = np.sqrt((E2 * I3 - L2) / (I2 * (I3 - I2)))
    C = np.sqrt((L2 - E2 * I1) / (I3 * (I3 - I1)))
    rate = np.sqrt((I3 - I2) * (L2 - E2 * I1) / (I1 * I2 * I3))
    m = (I2 - I1) * (E2 * I3 - L2) / ((I3 - I2) * (L2 - E2 * I1))
    tau0 = ellipkinc(np.arcsin(np.clip(w0[1] / B, -1, 1)), m)
    sn, cn, dn, _ = ellipj(rate * t + tau0, m)
    return np.c_[A * cn, B * sn, C * dn], (rate, m, tau0)


def run(tmp_path, w, t_end=None):
    overrides = {"w1": float(w[0]), "w2": float(w[1]), "w3": float(w[2])}
    path = tmp_path / "torque_free.h5"
    result = cdyn.run(SPEC, output=path, overrides=overrides, t_end=t_end)
    assert result.status == "ok"
    with h5py.File(path) as f:
        return result, f["bodies/body/omega_body"][:], f["bodies/body/quaternion"][:]


def test_omega_components_against_jacobi_elliptic_functions(tmp_path):
    w0 = np.array([1.0, 0.5, 0.8])
    result, omega, quaternion = run(tmp_path, w0)
    expected, _ = closed_form(w0, result.t)
    assert np.abs(omega - expected).max() < 1e-8
    # starts at the identity orientation, stays on the unit sphere
    np.testing.assert_array_equal(quaternion[0], [1, 0, 0, 0])
    assert np.abs(np.linalg.norm(quaternion, axis=1) - 1).max() < 1e-10
    # world-frame angular momentum is conserved (declared as invariants L_x, L_y, L_z)
    for name in ("L_x", "L_y", "L_z"):
        drift = result.invariants[name] - result.invariants[name][0]
        assert np.abs(drift).max() < 1e-9


def test_spin_about_the_intermediate_axis_flips_at_the_closed_form_time(tmp_path):
    eps = 0.01
    w0 = np.array([eps, 2.0, eps])
    # the first zero of w2 = B sn(tau): tau = 2 K(m), reached from tau0 at this rate
    _, (rate, m, tau0) = closed_form(w0, np.zeros(1))
    t_flip = (2 * ellipk(m) - tau0) / rate
    result, omega, _ = run(tmp_path, w0, t_end=1.5 * t_flip)
    w2 = omega[:, 1]
    k = np.flatnonzero((w2[:-1] > 0) & (w2[1:] <= 0))[0]
    t0, t1 = result.t[k], result.t[k + 1]
    crossing = t0 + (t1 - t0) * w2[k] / (w2[k] - w2[k + 1])
    assert w2[0] == pytest.approx(2.0)
    assert w2.min() < -1.99  # flipped over, not a wobble
    # linear interpolation between samples: within a small part of the sample spacing
    assert crossing == pytest.approx(t_flip, abs=0.05 * (t1 - t0))


@pytest.mark.parametrize("axis", [0, 2])
def test_spins_about_the_largest_and_smallest_axes_stay_close(tmp_path, axis):
    eps = 0.01
    w0 = np.full(3, eps)
    w0[axis] = 2.0
    _, omega, _ = run(tmp_path, w0)
    others = np.delete(omega, axis, axis=1)
    assert np.abs(others).max() < 5 * eps
    assert omega[:, axis].min() > 1.99
