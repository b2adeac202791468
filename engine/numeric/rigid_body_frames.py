"""Per-body datasets of a run with rigid bodies: quaternion, angular velocity in the body
and world frames, z-x-z Euler angles (numpy only; the run layer writes them).

The formulas are those of :mod:`cdyn.engine.spec.rigid_body`: omega_b = 2 G(p) p_dot,
omega = 2 E(p) p_dot, here divided by |p|^2 so that a drift of |p| off 1 (bounded by the
projection's tolerance) does not scale them.
"""

from __future__ import annotations

import numpy as np


def _g(p: np.ndarray) -> np.ndarray:
    """G(p) for each sample, shape (N, 3, 4)."""
    p0, p1, p2, p3 = p.T
    return np.stack([np.stack([-p1, p0, p3, -p2], -1), np.stack([-p2, -p3, p0, p1], -1),
                     np.stack([-p3, p2, -p1, p0], -1)], 1)


def _e(p: np.ndarray) -> np.ndarray:
    """E(p) for each sample, shape (N, 3, 4)."""
    p0, p1, p2, p3 = p.T
    return np.stack([np.stack([-p1, p0, -p3, p2], -1), np.stack([-p2, p3, p0, -p1], -1),
                     np.stack([-p3, -p2, p1, p0], -1)], 1)


def omega_body(p: np.ndarray, p_dot: np.ndarray) -> np.ndarray:
    """Body-frame angular velocity, shape (N, 3), of p, p_dot of shape (N, 4)."""
    return 2 * np.einsum("nij,nj->ni", _g(p), p_dot) / np.sum(p * p, 1)[:, None]


def omega_world(p: np.ndarray, p_dot: np.ndarray) -> np.ndarray:
    """World-frame angular velocity, shape (N, 3)."""
    return 2 * np.einsum("nij,nj->ni", _e(p), p_dot) / np.sum(p * p, 1)[:, None]


def rotation_matrices(p: np.ndarray) -> np.ndarray:
    """R(p / |p|) for each sample, shape (N, 3, 3): body frame -> world."""
    p = p / np.linalg.norm(p, axis=1)[:, None]
    p0, p1, p2, p3 = p.T
    return np.stack([
        np.stack([p0**2 + p1**2 - p2**2 - p3**2, 2*(p1*p2 - p0*p3), 2*(p1*p3 + p0*p2)], -1),
        np.stack([2*(p1*p2 + p0*p3), p0**2 - p1**2 + p2**2 - p3**2, 2*(p2*p3 - p0*p1)], -1),
        np.stack([2*(p1*p3 - p0*p2), 2*(p2*p3 + p0*p1), p0**2 - p1**2 - p2**2 + p3**2], -1),
    ], 1)


def euler_angles(p: np.ndarray) -> np.ndarray:
    """z-x-z Euler angles (phi, theta, psi), shape (N, 3), of R = Rz(phi) Rx(theta) Rz(psi).

    theta = acos(R33) in [0, pi]; phi = atan2(R13, -R23), psi = atan2(R31, R32), unwrapped
    along the samples (continuous through +-pi). At theta = 0 or pi only phi + psi (or
    phi - psi) is defined: the chart's singularity, which the quaternion does not have.
    """
    R = rotation_matrices(p)
    theta = np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0))
    phi = np.unwrap(np.arctan2(R[:, 0, 2], -R[:, 1, 2]))
    psi = np.unwrap(np.arctan2(R[:, 2, 0], R[:, 2, 1]))
    return np.stack([phi, theta, psi], 1)


def body_datasets(q: np.ndarray, q_dot: np.ndarray, columns: list[int]) -> dict:
    """The datasets of one body: ``quaternion`` (N, 4), ``omega_body``, ``omega_world``
    and ``euler_angles`` (N, 3), from q, q_dot of shape (N, n) and the body's quaternion
    columns."""
    p, p_dot = q[:, columns], q_dot[:, columns]
    return {"quaternion": p, "omega_body": omega_body(p, p_dot),
            "omega_world": omega_world(p, p_dot), "euler_angles": euler_angles(p)}
