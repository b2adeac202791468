"""The equilibrium equations split by their factors, and the subsystems not worth a solve.

A product vanishes where one of its factors does, so the real zeros of polynomial
equations E_1 = ... = E_k = 0 are the union, over the choices of one irreducible factor
f_i of each E_i, of the zeros of the subsystem f_1 = ... = f_k = 0 (a factor shared by
several equations satisfies them all). sympy's solve of the whole system computes a
Groebner basis of all of it at once; where one subsystem is a pair of curves of high
degree (Example 3: x1**7 - x1*x2**8 - x1*x2**4 + 1 = 0 on the constraint of degree 10, at
most 90 intersections and no closed form), that basis never finishes within the time
limit and even the easy components (x2 = 0 on the constraint) are lost to it.

:func:`split_systems` makes the subsystems; :func:`hopeless` says which of them have more
isolated solutions (Bezout's bound: the product of the degrees of n of the equations) than
a closed form can be expected for. The caller solves the others symbolically and leaves
the hopeless ones to the numeric search (its roots there become numeric sets).
"""

from __future__ import annotations

import sympy as sp

#: A square (or overdetermined) subsystem whose Bezout bound exceeds this is not solved
#: symbolically: its solutions are the roots of a univariate polynomial of up to that
#: degree, in general without radicals (Abel-Ruffini beyond degree 4; the examples'
#: solvable systems have bounds of at most 16: quadrics, circles, products of lines).
BEZOUT_MAX = 32
#: More subsystems than this: no split (the whole system is solved as it is).
MAX_SYSTEMS = 64


def _factors(e, q: list) -> list:
    """The distinct irreducible factors of the polynomial ``e`` that can vanish (constants
    and positive definite factors such as x2**4 + 1 left out)."""
    return [f for f, _ in sp.factor_list(e, *q)[1] if not _no_real_zero(sp.Poly(f, *q))]


def _no_real_zero(poly: sp.Poly) -> bool:
    """A constant, or positive coefficients on even powers only with a positive constant
    term (then the polynomial is >= its constant > 0 for real q)."""
    terms = poly.terms()
    if poly.total_degree() == 0:
        return True
    return all(c.is_positive and all(k % 2 == 0 for k in m) for m, c in terms) and \
        poly.coeff_monomial(1) != 0


def _same(f, g) -> bool:
    return sp.expand(f - g) == 0 or sp.expand(f + g) == 0


def split_systems(eqs: list, q: list) -> list[list] | None:
    """The subsystems of one factor per equation (see the module docstring).

    Returns None when an equation is not a polynomial in ``q`` or there would be more than
    :data:`MAX_SYSTEMS` subsystems.
    """
    if not all(e.is_polynomial(*q) for e in eqs):
        return None
    factors = [_factors(e, q) for e in eqs]
    systems: list[list] = []

    def choose(i: int, chosen: list) -> bool:
        if len(systems) > MAX_SYSTEMS:
            return False
        if i == len(factors):
            if not any(len(s) == len(chosen) and all(any(_same(f, g) for g in s)
                                                     for f in chosen) for s in systems):
                systems.append(chosen)
            return True
        if any(_same(f, g) for f in chosen for g in factors[i]):
            return choose(i + 1, chosen)
        return all(choose(i + 1, chosen + [f]) for f in factors[i])

    if not choose(0, []) or len(systems) > MAX_SYSTEMS:
        return None
    return systems


def bezout_bound(system: list, q: list) -> int | None:
    """Bezout's number of the n equations of lowest degree (the product of their total
    degrees: at most that many isolated solutions); None for fewer equations than
    unknowns (a continuum)."""
    if len(system) < len(q):
        return None
    degrees = sorted(sp.Poly(f, *q).total_degree() for f in system)
    bound = 1
    for d in degrees[:len(q)]:
        bound *= d
    return bound


def hopeless(system: list, q: list) -> bool:
    """Whether the subsystem is left to the numeric search (Bezout bound > BEZOUT_MAX)."""
    bound = bezout_bound(system, q)
    return bound is not None and bound > BEZOUT_MAX


def solve_all(systems: list[list], q: list) -> list[dict]:
    """sympy.solve of each system; the union of the solution dicts (each once)."""
    out: list[dict] = []
    for eqs in systems:
        for sol in sp.solve(eqs, list(q), dict=True):
            if sol not in out:
                out.append(sol)
    return out


def plan(eqs: list, q: list) -> tuple[list[list], str]:
    """The systems to solve symbolically and the note on what is left to the numeric
    search: the whole system, unless a subsystem of its factors is :func:`hopeless`
    (then the other subsystems; no system at all when every one is)."""
    systems = split_systems(eqs, q)
    if systems is None or not any(hopeless(s, q) for s in systems):
        return [eqs], ""
    left = [s for s in systems if hopeless(s, q)]
    where = "; ".join(", ".join(f"{sp.sstr(f)} = 0" for f in s) + f" (Bezout number "
                      f"{bezout_bound(s, q)})" for s in left)
    return ([s for s in systems if not hopeless(s, q)],
            f"symbolic solve skipped where {where}: more than {BEZOUT_MAX} isolated "
            "solutions possible, no closed form expected; numeric search there")
