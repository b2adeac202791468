"""The model layer: the symbolic constrained system derived from a validated spec.

It owns the symbolic quantities of the Udwadia–Kalaba equation built from a
:class:`~cdyn.engine.spec.document.Spec`: M, Q (with the potential's contribution), phi,
psi, the constraint equation A q_ddot = b, the derivatives the analytic Jacobian needs and
the explicit acceleration for display. Nothing here evaluates or integrates numerically
(the numeric layer does). It may import :mod:`cdyn.engine.spec` and
:mod:`cdyn.engine.errors` (and sympy, numpy), never a layer above it, also not inside
functions.

Modules
-------
system
    ``ConstrainedSystem``: the symbolic M, Q, phi, psi, A, b of one spec.
unilateral
    ``unilateral_terms``: the gaps of `constraints.unilateral`, G = dg/dq, g_t and the
    rest of the gap acceleration.
"""
