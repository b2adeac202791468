"""M and Q from a kinetic energy T(q, q_dot, t) and a Rayleigh function D(q, q_dot, t).

Lagrange's equations d/dt (dT/dq_dot) - dT/dq = Q with T = T2 + T1 + T0 (degree 2, 1, 0
in q_dot) are M q_ddot = Q + Q_T with

    M   = d2T / dq_dot dq_dot                                (n x n, free of q_dot),
    Q_T = dT/dq - (d2T / dq_dot dq) q_dot - d2T / dq_dot dt  (n),

where row i of the matrix d2T/dq_dot dq is d2T / dq_dot_i dq_j. T1 gives the gyroscopic
forces, T0 the centrifugal ones (dT0/dq). A Rayleigh function adds Q_D = -dD/dq_dot.
These are what the Udwadia-Kalaba equation takes as M and Q; nothing else changes.
"""

from __future__ import annotations

import sympy as sp


def _gradient(f: sp.Expr, variables: tuple[sp.Symbol, ...]) -> sp.Matrix:
    """df / d variables as a column, shape (len(variables), 1)."""
    return sp.Matrix([sp.diff(f, v) for v in variables])


def _jacobian(column: sp.Matrix, variables: tuple[sp.Symbol, ...]) -> sp.Matrix:
    """d column_i / d variables_j, shape (len(column), len(variables))."""
    return sp.Matrix(len(column), len(variables),
                     lambda i, j: sp.diff(column[i], variables[j]))


def mass_from_kinetic_energy(T: sp.Expr, q_dot: tuple[sp.Symbol, ...]) -> sp.Matrix:
    """M = d2T / dq_dot dq_dot, shape (n, n), entries expanded.

    Free of q_dot because T is at most quadratic in the velocities (the spec refuses
    any other T)."""
    p = _gradient(T, q_dot)
    return _jacobian(p, q_dot).applyfunc(sp.expand)


def kinetic_forces(T: sp.Expr, q: tuple[sp.Symbol, ...], q_dot: tuple[sp.Symbol, ...],
                   t: sp.Symbol) -> sp.Matrix:
    """Q_T = dT/dq - (d2T/dq_dot dq) q_dot - d2T/dq_dot dt, shape (n, 1), expanded.

    The velocity terms of Lagrange's equations that are not M q_ddot: Coriolis and
    centrifugal forces of T2, gyroscopic forces of T1 and the forces dT0/dq."""
    p = _gradient(T, q_dot)  # generalised momenta dT/dq_dot
    Q_T = _gradient(T, q) - _jacobian(p, q) * sp.Matrix(q_dot) - p.diff(t)
    return Q_T.applyfunc(sp.expand)


def dissipative_forces(D: sp.Expr, q_dot: tuple[sp.Symbol, ...]) -> sp.Matrix:
    """Q_D = -dD/dq_dot, shape (n, 1)."""
    return (-_gradient(D, q_dot)).applyfunc(sp.expand)
