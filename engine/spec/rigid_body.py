"""Rigid-body kinematics with unit quaternions, symbolic (the `bodies` section's algebra).

A body's orientation is the quaternion p = (p0, p1, p2, p3), scalar first, with |p| = 1.
It maps body-frame vectors to the world frame by the rotation matrix R(p) (its columns are
the body axes in the world frame). With the 3 x 4 matrices

    E(p) = [[-p1,  p0, -p3,  p2],        G(p) = [[-p1,  p0,  p3, -p2],
            [-p2,  p3,  p0, -p1],                [-p2, -p3,  p0,  p1],
            [-p3, -p2,  p1,  p0]]                [-p3,  p2, -p1,  p0]]

the angular velocity is omega = 2 E(p) p_dot in the world frame and omega_b = 2 G(p) p_dot
in the body frame, and conversely p_dot = (p (x) (0, omega_b)) / 2 = ((0, omega) (x) p) / 2
(quaternion products). G(p) p = 0, so T = omega_b^T J omega_b / 2 = 2 p_dot^T G^T J G p_dot
is singular along p: :func:`rotational_kinetic_energy` adds 2 k (p . p_dot)^2, which
vanishes on the motion (d|p|^2/dt = 2 p . p_dot = 0) and makes M positive definite.

Euler angles are the z-x-z angles (phi precession, theta nutation, psi spin) of
specs/lagrangian/heavy_top_euler.yaml: R = Rz(phi) Rx(theta) Rz(psi).
"""

from __future__ import annotations

import sympy as sp

#: Index of the rotation-matrix entry names: R[i][j] is ``<body>_R{i+1}{j+1}``.
AXES = ("x", "y", "z")


def rotation_matrix(p) -> sp.Matrix:
    """R(p), shape (3, 3): body frame -> world frame; a rotation for |p| = 1.

    Written homogeneous (quadratic in p, each entry scaled by |p|^2 off the unit sphere),
    so that it stays a polynomial of the coordinates.
    """
    p0, p1, p2, p3 = p
    return sp.Matrix([
        [p0**2 + p1**2 - p2**2 - p3**2, 2*(p1*p2 - p0*p3), 2*(p1*p3 + p0*p2)],
        [2*(p1*p2 + p0*p3), p0**2 - p1**2 + p2**2 - p3**2, 2*(p2*p3 - p0*p1)],
        [2*(p1*p3 - p0*p2), 2*(p2*p3 + p0*p1), p0**2 - p1**2 - p2**2 + p3**2]])


def e_matrix(p) -> sp.Matrix:
    """E(p), shape (3, 4): omega (world frame) = 2 E(p) p_dot."""
    p0, p1, p2, p3 = p
    return sp.Matrix([[-p1, p0, -p3, p2], [-p2, p3, p0, -p1], [-p3, -p2, p1, p0]])


def g_matrix(p) -> sp.Matrix:
    """G(p), shape (3, 4): omega_b (body frame) = 2 G(p) p_dot."""
    p0, p1, p2, p3 = p
    return sp.Matrix([[-p1, p0, p3, -p2], [-p2, -p3, p0, p1], [-p3, p2, -p1, p0]])


def omega_body(p, p_dot) -> sp.Matrix:
    """omega_b = 2 G(p) p_dot, shape (3, 1)."""
    return 2 * g_matrix(p) * sp.Matrix(p_dot)


def omega_world(p, p_dot) -> sp.Matrix:
    """omega = 2 E(p) p_dot, shape (3, 1)."""
    return 2 * e_matrix(p) * sp.Matrix(p_dot)


def rotational_kinetic_energy(p, p_dot, J: sp.Matrix) -> tuple[sp.Expr, sp.Expr]:
    """omega_b^T J omega_b / 2 and the regularising term 2 k (p . p_dot)^2.

    Parameters
    ----------
    p, p_dot : sequence of 4 sympy expressions
    J : sympy.Matrix, shape (3, 3)
        Inertia about the centre of mass, body frame.

    Returns
    -------
    T_rot, T_reg : sympy.Expr
        k = trace(J) / 3, the mean principal moment, so that the added direction of M
        (4 k p p^T) is scaled like the others (its eigenvalue on the unit sphere is 4 k,
        the rotational ones are 4 J_i). T_reg vanishes on the motion: p . p_dot = 0 is the
        derivative of |p|^2 = 1. Its Lagrange term, 4 k (p_dot . p_dot + p . p_ddot) p,
        vanishes too wherever the acceleration satisfies the constraint's second
        derivative, as every Udwadia-Kalaba acceleration does.
    """
    w = omega_body(p, p_dot)
    T_rot = (w.T * J * w)[0, 0] / 2
    k = J.trace() / 3
    s = sum(a * b for a, b in zip(p, p_dot, strict=True))
    return T_rot, 2 * k * s**2


def quaternion_product(a, b) -> tuple:
    """The Hamilton product a (x) b of two scalar-first quaternions."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0*b0 - a1*b1 - a2*b2 - a3*b3,
            a0*b1 + a1*b0 + a2*b3 - a3*b2,
            a0*b2 - a1*b3 + a2*b0 + a3*b1,
            a0*b3 + a1*b2 - a2*b1 + a3*b0)


def axis_angle_quaternion(axis, angle) -> tuple:
    """The unit quaternion of a rotation by ``angle`` about ``axis`` (not necessarily unit).

    Raises
    ------
    ValueError
        When the axis is the zero vector.
    """
    norm = sp.sqrt(sum(sp.sympify(a)**2 for a in axis))
    if norm == 0:
        raise ValueError("the axis is the zero vector")
    s = sp.sin(sp.sympify(angle) / 2) / norm
    return (sp.cos(sp.sympify(angle) / 2), axis[0] * s, axis[1] * s, axis[2] * s)


def euler_quaternion(phi, theta, psi) -> tuple:
    """The unit quaternion of the z-x-z Euler angles: qz(phi) (x) qx(theta) (x) qz(psi)."""
    qz1 = axis_angle_quaternion((0, 0, 1), phi)
    qx = axis_angle_quaternion((1, 0, 0), theta)
    qz2 = axis_angle_quaternion((0, 0, 1), psi)
    return quaternion_product(quaternion_product(qz1, qx), qz2)


def euler_rates_omega_world(phi, theta, psi, rates) -> tuple:
    """omega (world frame) of z-x-z Euler angle rates (phi_dot, theta_dot, psi_dot):
    phi_dot e_z + theta_dot (line of nodes) + psi_dot (body z axis)."""
    phi_dot, theta_dot, psi_dot = rates
    node = (sp.cos(phi), sp.sin(phi), 0)
    e3 = (sp.sin(theta) * sp.sin(phi), -sp.sin(theta) * sp.cos(phi), sp.cos(theta))
    return tuple(phi_dot * (1 if k == 2 else 0) + theta_dot * node[k] + psi_dot * e3[k]
                 for k in range(3))


def matrix_quaternion(R) -> tuple:
    """The unit quaternion (p0 >= 0) of a rotation matrix given as 3 x 3 floats
    (Shepperd's method: the largest of the four candidates, so no division by a small
    number).

    Raises
    ------
    ValueError
        When ``R`` is not a rotation (R^T R = I and det R = 1, to 1e-9).
    """
    R = [[float(R[i][j]) for j in range(3)] for i in range(3)]
    m = sp.Matrix(R)
    if (m.T * m - sp.eye(3)).norm() > 1e-9 or abs(m.det() - 1) > 1e-9:
        raise ValueError("is not a rotation matrix (R^T R = I and det R = 1 to 1e-9)")
    tr = R[0][0] + R[1][1] + R[2][2]
    candidates = [tr, R[0][0], R[1][1], R[2][2]]
    k = max(range(4), key=lambda i: candidates[i])
    if k == 0:
        s = 2 * (1 + tr) ** 0.5
        p = (s / 4, (R[2][1] - R[1][2]) / s, (R[0][2] - R[2][0]) / s, (R[1][0] - R[0][1]) / s)
    elif k == 1:
        s = 2 * (1 + R[0][0] - R[1][1] - R[2][2]) ** 0.5
        p = ((R[2][1] - R[1][2]) / s, s / 4, (R[0][1] + R[1][0]) / s, (R[0][2] + R[2][0]) / s)
    elif k == 2:
        s = 2 * (1 + R[1][1] - R[0][0] - R[2][2]) ** 0.5
        p = ((R[0][2] - R[2][0]) / s, (R[0][1] + R[1][0]) / s, s / 4, (R[1][2] + R[2][1]) / s)
    else:
        s = 2 * (1 + R[2][2] - R[0][0] - R[1][1]) ** 0.5
        p = ((R[1][0] - R[0][1]) / s, (R[0][2] + R[2][0]) / s, (R[1][2] + R[2][1]) / s, s / 4)
    if p[0] < 0:
        p = tuple(-x for x in p)
    return tuple(sp.Float(x, 17) for x in p)


def p_dot_of_omega(p, omega, frame: str) -> tuple:
    """p_dot of an angular velocity: (p (x) (0, omega_b)) / 2 in the body frame,
    ((0, omega) (x) p) / 2 in the world frame."""
    w = (0, *omega)
    prod = quaternion_product(p, w) if frame == "body" else quaternion_product(w, p)
    return tuple(sp.Rational(1, 2) * x for x in prod)


def cross(a, b) -> sp.Matrix:
    """a x b of two 3-vectors, shape (3, 1)."""
    return sp.Matrix(a).cross(sp.Matrix(b))
