"""Exact verdicts for linear systems: the system is its own linearisation.

A system is *linear* here when, with the parameter values substituted, M is constant, Q is
affine in (q, q_dot), the holonomic constraints are affine in q and the nonholonomic ones
affine in (q, q_dot), psi = B q_dot + C q + c with B, C constant (all free of t; C q is a
moving support, e.g. a turntable under a rolling ball). Then q_ddot (Eq. 5) is affine in
(q, q_dot) and the deviation x = (q - q*, q_dot) from any equilibrium obeys x' = J x
exactly, J = [[0, I], [dq_ddot/dq, dq_ddot/dq_dot]], shape (2n, 2n). The constraint
manifold {phi = 0, phi_q q_dot = 0, psi = 0} is, about every equilibrium alike, the subspace
V = {Phi dx_q = 0, Phi dx_v = 0, C dx_q + B dx_v = 0} (Phi = phi_q), which J maps into
itself (the constraints hold at every instant: d/dt of each row vanishes identically). With
N a basis of V, J N = N K, and K, shape (d, d), d = 2n - rank, is the first-order matrix
restricted to the constraint manifold.

The paper's Remark 1: a linear system is (conditionally) stable exactly when no eigenvalue
of K has a positive real part and every eigenvalue on the imaginary axis, zero included, is
semisimple; it is asymptotically stable when all have negative real parts. Otherwise it is
unstable: a positive real part, or a defective root on the axis (secular growth t^k).

Everything is decided in exact rational arithmetic, never by a floating-point rank: the
characteristic polynomial of K is factored over the rationals; an irreducible factor f of
multiplicity k has all roots in the left half-plane when its Hurwitz determinants are
positive, all on the imaginary axis when f(i w) = R(w) + i I(w) has deg f common real
roots (gcd(R, I), Sturm count); otherwise it has a root with positive real part (an
irreducible factor with one root on the axis is even or odd in lambda, so its other roots
come in pairs +-lambda). Its roots are semisimple when the null space of f(K) has dimension
k deg f (f is squarefree, so ker f(K) is the sum of the eigenspaces of its roots).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from cdyn.engine.analysis.lagrange_dirichlet import checked
from cdyn.engine.analysis.roots import axis_root_count, format_root
from cdyn.engine.analysis.verdicts import (
    CONCLUDES_ASYMPTOTIC,
    CONCLUDES_STABLE,
    CONCLUDES_UNSTABLE,
    LINEAR_SYSTEM,
    Hypothesis,
    TheoremResult,
    not_applicable,
)
from cdyn.engine.model.system import jacobian

LAM = sp.Symbol("lam")
#: Significant digits of the roots shown in the detail text.
SHOWN_DIGITS = 6


@dataclass(frozen=True)
class RootFactor:
    """One irreducible factor of det(lam I - K) over the rationals.

    Attributes
    ----------
    factor : sympy.Poly
    multiplicity : int
    place : {"left", "axis", "right"}
        Where its roots lie: all with negative real part, all on the imaginary axis, or
        at least one with positive real part.
    semisimple : bool
        Whether its roots have as many independent eigenvectors as their multiplicity
        (always True for multiplicity 1).
    longest_chain : int
        The length of the longest Jordan chain of its roots (1 when semisimple).
    roots : tuple of complex
        Its roots (distinct), for the text.
    drift : sympy.Matrix or None
        For a defective zero root with chains of length 2: K ker(K^2), shape (d, r), the
        directions (in the coordinates of V) a motion drifts along at constant velocity.
    """

    factor: sp.Poly
    multiplicity: int
    place: str
    semisimple: bool
    longest_chain: int
    roots: tuple[complex, ...]
    drift: sp.Matrix | None = None


@dataclass(frozen=True)
class LinearModel:
    """A linear system's restricted first-order matrix, or why the system is not linear.

    Attributes
    ----------
    hypotheses : tuple of Hypothesis
        The checks made, the failed one last (all met for a linear system).
    K : sympy.Matrix or None
        Shape (d, d), rational: J restricted to the constraint manifold (None when the
        system is not linear or its coefficients are not rational).
    N : sympy.Matrix or None
        Shape (2n, d): the basis of V (x = N y), whose first n rows are the coordinates.
    coordinates : tuple of str
        The names of q, for the text.
    """

    hypotheses: tuple[Hypothesis, ...]
    K: sp.Matrix | None
    N: sp.Matrix | None = None
    coordinates: tuple[str, ...] = ()

    @property
    def linear(self) -> bool:
        return self.K is not None


def _affine(e: sp.Expr, variables: tuple) -> int | None:
    """The total degree of ``e`` in ``variables`` when it is a polynomial in them (None
    when it is not one)."""
    # is_polynomial walks the tree without expanding it: a nonlinear model's Q (trig, many
    # terms) is turned down cheaply
    if not e.is_polynomial(*variables):
        return None
    return sp.Poly(e, *variables).total_degree() if e.free_symbols & set(variables) else 0


def _first_not_affine(exprs, variables: tuple, name: str) -> str | None:
    for k, e in enumerate(exprs):
        degree = _affine(e, variables)
        if degree is None or degree > 1:
            how = "not a polynomial" if degree is None else f"of degree {degree}"
            return f"{name}[{k}] = {sp.sstr(e)} is {how} in {', '.join(map(str, variables))}"
    return None


def linear_model(analysis) -> LinearModel:
    """Whether the system of ``analysis`` (a :class:`~.stability.StabilityAnalysis`) is
    linear and, if so, its restricted first-order matrix K."""
    system = analysis.problem.system
    subs = system.parameter_substitution()
    q, q_dot, n = tuple(system.q), tuple(system.q_dot), system.n
    state = q + q_dot
    moving = system.M.xreplace(subs).free_symbols & set(state)
    hyps, ok = checked(Hypothesis("M constant", not moving,
                                  f"M depends on {', '.join(sorted(map(str, moving)))}"
                                  if moving else "M is constant"))
    if not ok:
        return LinearModel(hyps, None)
    Q = [e.xreplace(subs) for e in system.Q]
    bad_Q = _first_not_affine(Q, state, "Q")
    hyps, ok = checked(*hyps, Hypothesis("Q affine in q and q_dot", bad_Q is None,
                                         bad_Q or "Q is affine"))
    if not ok:
        return LinearModel(hyps, None)
    phi = [sp.expand(e.xreplace(subs)) for e in system.phi]
    psi = [sp.expand(e.xreplace(subs)) for e in system.psi]
    bad_phi = _first_not_affine(phi, q, "phi")
    bad_psi = _first_not_affine(psi, state, "psi")
    hyps, ok = checked(
        *hyps,
        Hypothesis("holonomic constraints affine in q", bad_phi is None,
                   bad_phi or ("phi is affine" if phi else "no holonomic constraints")),
        Hypothesis("nonholonomic constraints affine in q and q_dot", bad_psi is None,
                   bad_psi or ("psi = B q_dot + C q + c" if psi else
                               "no nonholonomic constraints")))
    if not ok:
        return LinearModel(hyps, None)
    Jq, Jv = analysis.J_q, analysis.J_v
    J = sp.zeros(2 * n, 2 * n)
    J[:n, n:] = sp.eye(n)
    J[n:, :n] = Jq.applyfunc(sp.cancel)
    J[n:, n:] = Jv.applyfunc(sp.cancel)
    Phi = jacobian(sp.Matrix(phi), q) if phi else sp.zeros(0, n)
    B = jacobian(sp.Matrix(psi), q_dot) if psi else sp.zeros(0, n)
    Cq = jacobian(sp.Matrix(psi), q) if psi else sp.zeros(0, n)
    C = sp.BlockMatrix([[Phi, sp.zeros(Phi.rows, n)], [sp.zeros(Phi.rows, n), Phi],
                        [Cq, B]]).as_explicit() if system.m else None
    entries = list(J) + (list(C) if C is not None else [])
    irrational = next((e for e in entries if not sp.sympify(e).is_Rational), None)
    exact = Hypothesis("rational coefficients (exact arithmetic)", irrational is None,
                       "J and the constraint matrix are rational" if irrational is None else
                       f"the coefficient {sp.sstr(irrational)} is not a rational number: "
                       "the exact test needs rational coefficients")
    hyps, ok = checked(*hyps, exact)
    if not ok:
        return LinearModel(hyps, None)
    N = sp.Matrix.hstack(*C.nullspace()) if C is not None else sp.eye(2 * n)
    if N.cols == 0:
        return LinearModel(hyps, sp.zeros(0, 0))
    if C is not None and any(e != 0 for e in C * J * N):
        # A q_ddot = 0 holds identically for consistent linear constraints; this would be a
        # model whose constraints are not invariant: decide nothing.
        return LinearModel(hyps + (Hypothesis("constraint manifold invariant", False,
                                              "J does not map it into itself"),), None)
    K = (N.T * N).inv() * N.T * J * N
    return LinearModel(hyps, K, N, tuple(map(str, q)))


def _hurwitz(coeffs: list) -> bool:
    """Whether every root of the polynomial (coefficients from the highest power, the
    first positive) has a negative real part: all Hurwitz determinants positive."""
    from cdyn.engine.analysis.stability import hurwitz_determinants

    return all(d > 0 for d in hurwitz_determinants(coeffs))


def _nullity(A: sp.Matrix) -> int:
    return A.cols - A.rank()


def _poly_at(f: sp.Poly, K: sp.Matrix) -> sp.Matrix:
    """f(K) by Horner's rule (exact)."""
    out = sp.zeros(K.rows, K.cols)
    for c in f.all_coeffs():
        out = out * K + c * sp.eye(K.rows)
    return out


def root_factors(K: sp.Matrix) -> list[RootFactor]:
    """The irreducible factors of det(lam I - K) with where their roots lie and whether
    they are semisimple (exact)."""
    if K.rows == 0:
        return []
    p = K.charpoly(LAM)
    out = []
    for f, k in sp.factor_list(p.as_expr(), LAM)[1]:
        f = sp.Poly(f, LAM, domain="QQ")
        if f.LC() < 0:
            f = -f
        if _hurwitz(f.all_coeffs()):
            place = "left"
        elif axis_root_count(f) == f.degree():
            place = "axis"
        else:
            place = "right"
        semisimple, chain, drift = True, 1, None
        if k > 1 and place != "right":
            fK = _poly_at(f, K)
            semisimple = _nullity(fK) == k * f.degree()
            if not semisimple:  # the smallest j with ker f(K)^j of full dimension k deg f
                power, chain = fK, 1
                while _nullity(power) < k * f.degree():
                    power, chain = power * fK, chain + 1
                if chain == 2 and f.degree() == 1 and f.all_coeffs()[-1] == 0:
                    # x(t) = x0 + t K x0 on ker K^2: the velocities K x0 span the drift
                    drift = K * sp.Matrix.hstack(*power.nullspace())
        roots = tuple(sorted((complex(r) for r in f.nroots(n=SHOWN_DIGITS + 9)),
                             key=lambda r: (r.real, -r.imag)))
        if place == "axis":  # exactly on the axis (counted), whatever the rounding says
            roots = tuple(complex(0.0, r.imag) for r in roots)
        out.append(RootFactor(f, k, place, semisimple, chain, roots, drift))
    return out


def _shown(factors: list[RootFactor]) -> str:
    return ", ".join(format_root(r, f.multiplicity) for f in factors for r in f.roots)


def linear_system(model: LinearModel, s=None) -> TheoremResult:
    """The exact verdict of a linear system (the same at every equilibrium ``s``)."""
    if not model.linear:
        return not_applicable(LINEAR_SYSTEM, model.hypotheses)
    factors = root_factors(model.K)
    hyps = model.hypotheses
    right = [f for f in factors if f.place == "right"]
    axis = [f for f in factors if f.place == "axis"]
    defective = [f for f in axis if not f.semisimple]
    dim = f"the restricted first-order matrix K ({model.K.rows} x {model.K.rows})"
    if right:
        worst = max((r for f in right for r in f.roots), key=lambda r: r.real)
        return TheoremResult(LINEAR_SYSTEM, True, CONCLUDES_UNSTABLE,
                             f"{dim} has a root with positive real part "
                             f"({_shown([_only(right, worst)])}): unstable", (), hyps)
    if defective:
        zero_only = all(f.factor.degree() == 1 and f.factor.all_coeffs()[-1] == 0
                        for f in defective)
        drift = zero_only and all(f.longest_chain == 2 for f in defective)
        text = "; ".join(f"{_shown([f])}: Jordan chain of length {f.longest_chain}"
                         for f in defective)
        how = ("motions drift along the set of equilibria with constant velocity "
               "(q = q* + v t)" if drift else
               f"motions grow like t^{max(f.longest_chain for f in defective) - 1}")
        if drift:
            how += _drifting(model, defective[0].drift)
        return TheoremResult(LINEAR_SYSTEM, True, CONCLUDES_UNSTABLE,
                             f"{dim} has roots on the imaginary axis that are not semisimple "
                             f"({text}): {how}: unstable", (), hyps, drift_only=drift)
    if axis:
        others = ", the others have negative real parts" if len(axis) < len(factors) else ""
        return TheoremResult(LINEAR_SYSTEM, True, CONCLUDES_STABLE,
                             f"every root of {dim} is on the imaginary axis or in the left "
                             f"half-plane, and those on the axis are semisimple "
                             f"({_shown(axis)}){others}: stable, not asymptotically", (), hyps)
    return TheoremResult(LINEAR_SYSTEM, True, CONCLUDES_ASYMPTOTIC,
                         f"every root of {dim} has a negative real part: asymptotically "
                         "stable", (), hyps)


def _drifting(model: LinearModel, drift: sp.Matrix) -> str:
    """Which coordinates drift (those with a nonzero component in the drift directions)
    and which stay near: the rest of a motion is bounded, its roots semisimple."""
    n = len(model.coordinates)
    moving = model.N[:n, :] * drift
    names = [c for i, c in enumerate(model.coordinates) if any(e != 0 for e in moving[i, :])]
    still = [c for c in model.coordinates if c not in names]
    text = f" in {', '.join(names)}"
    return text + (f"; {', '.join(still)} stay near (bounded)" if still else "")


def _only(factors: list[RootFactor], root: complex) -> RootFactor:
    """The factor holding ``root``, with that root alone (for the text)."""
    f = next(f for f in factors if root in f.roots)
    return RootFactor(f.factor, f.multiplicity, f.place, f.semisimple, f.longest_chain,
                      (root,))


def critical_case_sentence(result: TheoremResult) -> str:
    """Why an undecided critical case stays "inconclusive": the system is not linear (the
    failed hypothesis), so the roots on the imaginary axis leave the decision to the
    nonlinear terms."""
    failed = next((h for h in reversed(result.hypotheses) if not h.met), None)
    why = failed.detail if failed is not None else "not linear"
    return (f"{LINEAR_SYSTEM}: not applicable ({why}): the roots on the imaginary axis "
            "(the critical roots) leave the decision to the nonlinear terms, which no test "
            "here decides")
