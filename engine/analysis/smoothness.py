"""Whether the forces and constraints are defined, and differentiable, at rest.

Every equilibrium lies at q_dot = 0, so `cdyn equilibria` evaluates the forces there and
the Main Result differentiates them there. A spec may give velocity terms that are not:
a `dissipation` of 1/x_dot or sqrt(x_dot) (accepted with a warning, since a power-law drag
is a Rayleigh-like function) has a force -dD/dq_dot that is infinite at rest, and one of
(x_dot**2)**(3/4) a force that is finite at rest but whose derivative is infinite there (no
linearisation). This module finds the first such piece, named by its spec field, so the
command can say so instead of failing on an infinite number (or printing nan).
"""

from __future__ import annotations

import sympy as sp

from cdyn.engine.errors import SpecError
from cdyn.engine.model.lagrangian import dissipative_forces, kinetic_forces
from cdyn.engine.model.system import ConstrainedSystem, jacobian

#: What a value that is not a finite number looks like after substituting q_dot = 0.
_NOT_FINITE = (sp.zoo, sp.nan, sp.oo, -sp.oo)


def _not_finite(expr: sp.Expr) -> bool:
    """True when ``expr`` (with q_dot = 0 substituted) is infinite or undefined, or holds a
    DiracDelta (the derivative of a sign(q_dot) friction force)."""
    return expr.has(*_NOT_FINITE) or expr.has(sp.DiracDelta)


def velocity_pieces(system: ConstrainedSystem) -> list[tuple[str, sp.Expr]]:
    """The pieces of the model that depend on q_dot, each named by its spec field:
    ``forces[i]``, ``dissipation`` (its force -dD/dq_dot, row i), ``kinetic_energy`` (its
    velocity forces) and ``constraints.nonholonomic[k]``; parameter values substituted."""
    spec = system.spec
    subs = spec.parameter_substitution()
    q, q_dot, t = system.q, system.q_dot, system.t
    pieces: list[tuple[str, sp.Expr]] = [(f"forces[{i}]", f) for i, f in
                                          enumerate(spec.forces)]
    if spec.dissipation is not None:
        pieces += [("dissipation", f) for f in dissipative_forces(spec.dissipation, q_dot)]
    if spec.kinetic_energy is not None:
        pieces += [("kinetic_energy", f) for f in
                   kinetic_forces(spec.kinetic_energy, q, q_dot, t)]
    _, names = spec.constraint_names()
    pieces += list(zip(names, spec.nonholonomic, strict=True))
    return [(name, e.xreplace(subs)) for name, e in pieces]


def rest_singularity(system: ConstrainedSystem, order: int) -> tuple[str, str] | None:
    """The first piece that is not finite at rest (``order`` 0) or whose derivative in
    q_dot is not finite at rest (``order`` 1): (spec field, text of the offending
    expression), or None when every piece is."""
    q_dot = system.q_dot
    zero_v = {v: 0 for v in q_dot}
    for name, expr in velocity_pieces(system):
        if order == 0:
            if _not_finite(expr.xreplace(zero_v)):
                return name, sp.sstr(expr)
            continue
        for v, d in zip(q_dot, jacobian(sp.Matrix([expr]), q_dot), strict=True):
            if _not_finite(d.xreplace(zero_v)):
                return name, f"d/d{v} of {sp.sstr(expr)} = {sp.sstr(d)}"
    return None


def not_finite_at_rest(exprs) -> bool:
    """Whether any of ``exprs`` (already at q_dot = 0) is infinite or undefined."""
    return any(_not_finite(sp.sympify(e)) for e in exprs)


def undefined_at_rest(system: ConstrainedSystem) -> SpecError:
    """The error for a model whose forces (or constraints) are infinite or undefined at
    q_dot = 0, where every equilibrium lies: the field is named (a `dissipation` of
    1/x_dot or sqrt(x_dot) has a force -dD/dq_dot infinite at rest)."""
    found = rest_singularity(system, 0)
    field_name, shown = found if found is not None else ("spec", "q_ddot")
    what = {"dissipation": "its force -dD/dq_dot", "kinetic_energy": "its velocity force",
            "spec": "q_ddot"}.get(field_name, "the expression")
    return system.spec.problem(field_name, (
        f"{what} = {shown} is infinite or undefined at rest (q_dot = 0), where every "
        "equilibrium lies; `cdyn equilibria` needs forces and constraints defined at rest"))
