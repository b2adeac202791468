"""The Lagrangian sections of a spec: `kinetic_energy` T(q, q_dot, t) and `dissipation`
D(q, q_dot, t), and which energy (if any) the system conserves.

`kinetic_energy` is the alternative to `mass`: the model layer derives M = d2T/dq_dot2 and
the velocity forces from it (:mod:`cdyn.engine.model.lagrangian`). Here T is read and
checked: at most quadratic in the velocities, T = T2 + T1 + T0 (each Tk homogeneous of
degree k in q_dot), with every velocity in T2 (otherwise M is singular everywhere).
`dissipation` is a Rayleigh function; it adds -dD/dq_dot to the forces.

:func:`energy_verdict` decides whether T + V (``energy``) or the Jacobi integral
h = T2 - T0 + V (``jacobi_integral``) is conserved, and says why or why not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from cdyn.engine.spec.reader import SpecReader

#: The invariant T + V, conserved when T = T2 and nothing works on the system.
ENERGY = "energy"
#: The invariant h = T2 - T0 + V, conserved when T has T1 or T0 terms (a rotating frame, a
#: steadily driven coordinate) and otherwise the conditions of ``energy`` hold.
JACOBI_INTEGRAL = "jacobi_integral"
#: The highest degree in the velocities a kinetic energy may have.
MAX_VELOCITY_DEGREE = 2
#: An eigenvalue of d2D/dq_dot2 below -DISSIPATION_RTOL times its largest |eigenvalue| is
#: negative: rounding in a semidefinite C (q_dot1 - q_dot2)**2 stays far above it.
DISSIPATION_RTOL = 1e-10


@dataclass(frozen=True)
class EnergyVerdict:
    """Whether the system conserves an energy, and which.

    Attributes
    ----------
    name : str or None
        :data:`ENERGY`, :data:`JACOBI_INTEGRAL`, or None when nothing is conserved.
    expression : sympy.Expr or None
        The conserved quantity (None when nothing is conserved).
    reason : str
        What makes it conserved, or the first condition that fails.
    """

    name: str | None
    expression: sp.Expr | None
    reason: str

    @property
    def conserved(self) -> bool:
        return self.name is not None


def velocity_degree_parts(T: sp.Expr, q_dot: tuple[sp.Symbol, ...]
                          ) -> tuple[sp.Expr, sp.Expr, sp.Expr] | None:
    """(T2, T1, T0): the parts of T homogeneous of degree 2, 1 and 0 in ``q_dot``.

    Returns None when T is not a polynomial of degree at most
    :data:`MAX_VELOCITY_DEGREE` in the velocities.
    """
    scale = sp.Dummy("s")
    scaled = sp.expand(T.xreplace({v: scale * v for v in q_dot}))
    try:
        poly = sp.Poly(scaled, scale)
    except sp.PolynomialError:
        return None
    if poly.degree() > MAX_VELOCITY_DEGREE:
        return None
    return tuple(sp.expand(poly.coeff_monomial(scale**k)) for k in (2, 1, 0))


def read_kinetic_energy(reader: SpecReader, names: dict[str, sp.Basic],
                        q_dot: tuple[sp.Symbol, ...]) -> sp.Expr | None:
    """`kinetic_energy`: T(q, q_dot, t), at most quadratic in the velocities, with every
    velocity in its quadratic part; None when absent or refused.

    Refused beside `mass` (the message says which to keep).
    """
    node = reader.section("kinetic_energy")
    if node is None:
        return None
    if reader.section("mass") is not None:
        reader.fail("kinetic_energy", "is given together with `mass`: keep one. Keep "
                    "`kinetic_energy` and cdyn derives M = d2T/dq_dot2 and the velocity "
                    "forces from it, or keep `mass` and remove `kinetic_energy`", node)
        return None
    T = reader.expression(node, "kinetic_energy", names)
    if T is None:
        return None
    parts = velocity_degree_parts(T, q_dot)
    if parts is None:
        reader.fail("kinetic_energy", "must be a polynomial of degree at most "
                    f"{MAX_VELOCITY_DEGREE} in the velocities "
                    f"({', '.join(v.name for v in q_dot)}): T = T2 + T1 + T0", node)
        return None
    missing = [v.name for v in q_dot if not parts[0].has(v)]
    if missing:
        reader.fail("kinetic_energy", f"has no quadratic term in {', '.join(missing)}: "
                    "M = d2T/dq_dot2 would be singular everywhere", node)
        return None
    return T


def read_dissipation(reader: SpecReader, names: dict[str, sp.Basic],
                     q_dot: tuple[sp.Symbol, ...]) -> sp.Expr | None:
    """`dissipation`: a Rayleigh function D(q, q_dot, t); adds -dD/dq_dot to the forces.

    None when absent, refused, or free of velocities (with a warning: it adds no force).
    """
    node = reader.section("dissipation")
    if node is None:
        return None
    D = reader.expression(node, "dissipation", names)
    if D is None:
        return None
    if not D.free_symbols & set(q_dot):
        reader.warnings.append(f"{reader.source}:{node.line}: dissipation: contains no "
                               "velocities, so it adds no force; ignored")
        return None
    if not _is_quadratic_form(D, q_dot):
        # Allowed (a power-law drag is a Rayleigh-like function too), but said: the force is
        # then not linear in the velocities, and a D of a non-quadratic form is easily a typo.
        reader.warnings.append(
            f"{reader.source}:{node.line}: dissipation: not a quadratic form in the "
            "velocities (a Rayleigh function is D = q_dot^T C(q) q_dot / 2); its force "
            "-dD/dq_dot is used as written")
    return D


def refuse_indefinite_dissipation(reader: SpecReader, D: sp.Expr | None,
                                  q: tuple[sp.Symbol, ...], q_dot: tuple[sp.Symbol, ...],
                                  t: sp.Symbol, substitution: dict[sp.Symbol, sp.Expr],
                                  state: dict[sp.Symbol, sp.Expr]) -> None:
    """Refuse a `dissipation` whose second derivative C = d2D/dq_dot2 has a negative
    eigenvalue at the initial state: a Rayleigh function D = q_dot^T C q_dot / 2 with C
    not positive semidefinite puts energy in (a sign slip in a damping coefficient).

    C is evaluated at the parameter values, t = t_start and the initial values the spec
    gives (``state``); when it depends on a value the spec leaves to be solved, or is not
    finite there, nothing is said (the run's own checks see that state). An eigenvalue
    below -:data:`DISSIPATION_RTOL` times C's largest |eigenvalue| is negative (not
    rounding).

    Parameters
    ----------
    state : dict of sympy.Symbol to sympy.Expr
        t, and the initial q and q_dot that the spec gives.
    """
    if D is None:
        return
    present = [v for v in q_dot if v in D.free_symbols]
    found = _velocity_hessian(D, present, substitution, state)
    if found is None:
        return
    C, depends = found
    eigenvalues, vectors = np.linalg.eigh((C + C.T) / 2)
    scale = float(np.abs(eigenvalues).max())
    negative = eigenvalues < -DISSIPATION_RTOL * scale
    if not negative.any():
        return
    weight = np.sqrt((vectors[:, negative] ** 2).sum(axis=1))
    along = [present[k].name for k in np.flatnonzero(weight >= 0.3 * weight.max())]
    count = int(negative.sum())
    shown = ", ".join(f"{s.name} = {float(v):.6g}" for s, v in state.items() if s in depends)
    reader.fail("dissipation", f"is not positive semidefinite in the velocities: "
                f"d2D/dq_dot2 has {count} negative eigenvalue{'s' if count > 1 else ''}, "
                f"the lowest {eigenvalues[0]:.6g}, along {_some(along)}, at the initial "
                f"state ({shown or 'C does not depend on it'}); D = q_dot^T C q_dot / 2 "
                "with a negative direction of C puts energy in instead of taking it out "
                "(is a damping coefficient's sign wrong?)")


def _velocity_hessian(D: sp.Expr, present: list[sp.Symbol],
                      substitution: dict[sp.Symbol, sp.Expr],
                      state: dict[sp.Symbol, sp.Expr]) -> tuple[np.ndarray, set] | None:
    """(C, depends): C = d2D/dq_dot2 over the velocities ``present``, shape (k, k), at
    the parameter values and ``state``, and the symbols of ``state`` it depends on; None
    when it depends on a value not given or is not a finite real matrix there.

    Term by term (a family's D is a sum of N terms in a few velocities each), positions
    and parameters substituted first, so that each term is differentiated only by its own
    velocities."""
    at = {v: k for k, v in enumerate(present)}
    fixed = {s: v for s, v in {**substitution, **state}.items() if s not in at}
    C = np.zeros((len(present), len(present)))
    depends: set = set()
    try:
        for term in sp.Add.make_args(sp.expand(D, deep=False)):
            own = term.free_symbols & at.keys()
            if not own:
                continue
            depends |= term.free_symbols & state.keys() - at.keys()
            term = term.xreplace(fixed)
            for vi in own:
                gradient = sp.diff(term, vi)
                for vj in gradient.free_symbols & own:
                    second = sp.diff(gradient, vj)
                    depends |= second.free_symbols & state.keys()
                    entry = second.xreplace(state)
                    if entry.free_symbols:
                        return None
                    C[at[vi], at[vj]] += float(entry.evalf())
    except (TypeError, ValueError, ArithmeticError):
        return None
    return (C, depends) if present and np.isfinite(C).all() else None


def _some(names: list[str], most: int = 6) -> str:
    return ", ".join(names) if len(names) <= most else \
        f"{', '.join(names[:most])}, ... ({len(names)} velocities)"


def _is_quadratic_form(D: sp.Expr, q_dot: tuple[sp.Symbol, ...]) -> bool:
    """Whether D is a homogeneous polynomial of degree 2 in the velocities."""
    present = [v for v in q_dot if v in D.free_symbols]
    try:
        poly = sp.Poly(sp.expand(D), *present)
    except sp.PolynomialError:
        return False
    return all(sum(monomial) == 2 for monomial in poly.monoms())


def energy_verdict(T_parts: tuple[sp.Expr, sp.Expr, sp.Expr], potential: sp.Expr | None,
                   forces: sp.Matrix, dissipation: sp.Expr | None,
                   holonomic: list[sp.Expr], nonholonomic: list[sp.Expr],
                   q_dot: tuple[sp.Symbol, ...], t: sp.Symbol,
                   substitution: dict[sp.Symbol, sp.Expr]) -> EnergyVerdict:
    """Which energy the system conserves, if any.

    T + V (T = T2) or the Jacobi integral h = T2 - T0 + V (T1 or T0 present) is conserved
    when T and V are free of t, there are no `forces` and no `dissipation` (or they
    vanish at the parameter values, e.g. a damping coefficient set to 0), and the
    constraints are catastatic: phi free of t, psi free of t and homogeneous of degree 1
    in q_dot (then the ideal constraint forces do no work, lam^T psi = 0).

    Parameters
    ----------
    T_parts : (T2, T1, T0)
    potential : sympy.Expr or None
    forces : sympy.Matrix, shape (n, 1)
    dissipation : sympy.Expr or None
    holonomic, nonholonomic : list of sympy.Expr
    q_dot : tuple of sympy.Symbol
    t : sympy.Symbol
    substitution : dict of sympy.Symbol to sympy.Expr
        The parameter values, at which `forces` and `dissipation` are checked for 0.
    """
    T2, T1, T0 = T_parts
    V = potential if potential is not None else sp.Integer(0)
    forces = forces.xreplace(substitution).applyfunc(sp.expand)
    if dissipation is not None and sp.expand(dissipation.xreplace(substitution)) == 0:
        dissipation = None
    reason = _first_failed_condition(T2 + T1 + T0, V, forces, dissipation, holonomic,
                                     nonholonomic, q_dot, t)
    if reason is not None:
        return EnergyVerdict(None, None, reason)
    if T1 == 0 and T0 == 0:
        return EnergyVerdict(ENERGY, T2 + V, "T + V (T and V are free of t, no forces or "
                             "dissipation, catastatic constraints)")
    return EnergyVerdict(JACOBI_INTEGRAL, T2 - T0 + V,
                         "h = T2 - T0 + V (T has terms of degree "
                         f"{', '.join(k for k, p in (('1', T1), ('0', T0)) if p != 0)} in "
                         "the velocities; T and V are free of t, no forces or dissipation, "
                         "catastatic constraints)")


def _first_failed_condition(T: sp.Expr, V: sp.Expr, forces: sp.Matrix,
                            dissipation: sp.Expr | None, holonomic: list[sp.Expr],
                            nonholonomic: list[sp.Expr], q_dot: tuple[sp.Symbol, ...],
                            t: sp.Symbol) -> str | None:
    """The first condition of :func:`energy_verdict` that fails, as a reason, or None."""
    if T.has(t):
        return "the kinetic energy depends on t"
    if V.has(t):
        return "the potential depends on t"
    if any(f != 0 for f in forces):
        return "`forces` are given (they may do work)"
    if dissipation is not None:
        return "`dissipation` is given"
    if any(phi.has(t) for phi in holonomic):
        return "a holonomic constraint depends on t (rheonomic)"
    if any(psi.has(t) for psi in nonholonomic):
        return "a nonholonomic constraint depends on t"
    scale = sp.Dummy("s")
    for psi in nonholonomic:
        scaled = psi.xreplace({v: scale * v for v in q_dot})
        if sp.simplify(scaled - scale * psi) != 0:
            return ("a nonholonomic constraint is not homogeneous of degree 1 in the "
                    "velocities (its constraint force may do work)")
    return None
