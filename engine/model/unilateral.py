"""The symbolic terms of the unilateral rows g(q, t) >= 0 (`constraints.unilateral`).

For each row, with G = dg/dq (1 x n) and g_t = dg/dt,

    g_dot = G q_dot + g_t,      g_ddot = G q_ddot + rest,
    rest = d(g_dot)/dq . q_dot + d(g_dot)/dt,

so that an active row (held at g = 0) adds the row G to A and -rest to b of Eq. (5)
(A q_ddot = b reads g_ddot = 0), and the contact problems of
:mod:`cdyn.engine.integrate.contact` read the gap acceleration as G q_ddot + rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from cdyn.engine.spec.document import Spec


@dataclass(frozen=True)
class UnilateralTerms:
    """The k unilateral rows of a spec, symbolically.

    Attributes
    ----------
    gap : list of sympy.Expr, length k
        g(q, t).
    G : sympy.Matrix (k, n)
        dg/dq.
    g_t : list of sympy.Expr, length k
        dg/dt.
    rest : list of sympy.Expr, length k
        g_ddot - G q_ddot, a function of (q, q_dot, t).
    restitution : list of sympy.Expr, length k
        e of each row (numbers or parameters).
    """

    gap: list
    G: sp.Matrix
    g_t: list
    rest: list
    restitution: list


def unilateral_terms(spec: Spec) -> UnilateralTerms:
    """The :class:`UnilateralTerms` of ``spec.unilateral`` (k = 0 gives empty terms)."""
    q, q_dot, t = list(spec.q), list(spec.q_dot), spec.t
    gaps = [sp.sympify(row.gap) for row in spec.unilateral]
    G = sp.Matrix([[sp.diff(g, x) for x in q] for g in gaps]) if gaps else \
        sp.zeros(0, len(q))
    g_t = [sp.diff(g, t) for g in gaps]
    rest = []
    for k in range(len(gaps)):
        g_dot = sum((G[k, j] * q_dot[j] for j in range(len(q))), sp.Integer(0)) + g_t[k]
        rest.append(sum((sp.diff(g_dot, q[j]) * q_dot[j] for j in range(len(q))),
                        sp.Integer(0)) + sp.diff(g_dot, t))
    return UnilateralTerms(gaps, G, g_t, rest, [row.restitution for row in spec.unilateral])
