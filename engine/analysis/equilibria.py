"""Equilibrium sets of a constrained system: states with q_dot = 0 and q_ddot = 0 on phi = 0.

Symbolic first: the numerators of q_ddot(q, 0) (Eq. 5) and phi(q) are factored and solved
exactly with sympy (in a child process under a time limit); each solution is a component:
an isolated point, or a continuum whose free coordinates are its parameters. Two branches
that differ only in the sign of a square root are merged into one curve, and a curve
(u - a)^2 + (v - b)^2 = r^2 is recognized as a circle and parametrized by an angle.
Only real components are kept (sums of even powers are split into their variables).
Subsystems of the equations' factors with more isolated solutions than a closed form can be
expected for are left to the numeric search (:mod:`.factor_split`).

Numerically, always: multi-start least squares inside `equilibria.bounds`, deduplicated;
every numeric root must lie on a symbolic component (else it is reported as a numeric set,
with its dimension n - rank of the Jacobian of the equilibrium equations). When the symbolic
solve fails or times out, the numeric sets are the answer.
"""

from __future__ import annotations

import multiprocessing
import pickle
import subprocess
import sys
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from cdyn.engine.analysis import factor_split, multistart, smoothness
from cdyn.engine.analysis.double_cover import merge_double_cover
from cdyn.engine.analysis.factor_split import solve_all
from cdyn.engine.model.system import ConstrainedSystem

#: Default time limit of the symbolic solve (s); `equilibria.symbolic_timeout` overrides it.
SYMBOLIC_TIMEOUT = 30.0
#: Time a separate solver interpreter gets to start (import sympy) beyond the time limit (s).
SUBPROCESS_STARTUP = 20.0
#: Default number of starts of the numeric search; `equilibria.starts` overrides it.
NUMERIC_STARTS = 200
#: Default half-width of the numeric search box; `equilibria.bounds` overrides it per coordinate.
DEFAULT_BOUND = 10.0
#: A numeric root is accepted when the equilibrium residual is below this.
ROOT_TOL = 1e-9
#: Two numeric roots closer than this (relative) are one. Least squares converges only
#: linearly to a multiple root (Example 9A's origin is a root of r^2), so roots are
#: resolved no finer than this.
DEDUP_TOL = 1e-4
#: A numeric root is attributed to a symbolic isolated point within this many remaining
#: Gauss-Newton steps (a simple root leaves a step ~1e-16; a multiple root one ~|x - p|/k).
MULTIPLE_ROOT_REACH = 10.0
#: The name of the angle parameter of a circle.
ANGLE = "theta"


@dataclass
class EquilibriumSet:
    """One component of the equilibrium set.

    Attributes
    ----------
    kind : {"isolated", "continuum"}
    dimension : int
    parameters : list of sympy.Symbol
        Free coordinates (or the angle ``theta``) of a continuum; empty for a point.
    parametrization : dict of sympy.Symbol to sympy.Expr
        Every coordinate as a function of the parameters.
    equations : list of sympy.Expr
        Defining equations (each = 0).
    ranges : dict of sympy.Symbol to (low, high)
        Parameter ranges (None for unbounded ends).
    source : {"symbolic", "numeric"}
    shape : str
        "point", "line", "circle", "curve", "surface", ...
    """

    kind: str
    dimension: int
    parameters: list
    parametrization: dict
    equations: list
    ranges: dict = field(default_factory=dict)
    source: str = "symbolic"
    shape: str = "point"

    def point(self) -> dict | None:
        if self.kind != "isolated":
            return None
        return {str(k): float(v) for k, v in self.parametrization.items()}


@dataclass
class EquilibriumProblem:
    """The equilibrium equations of a spec, with parameter values substituted (exact)."""

    system: ConstrainedSystem
    q: tuple
    accel0: list  # q_ddot(q, 0), cancelled
    equations: list  # numerators of accel0 and phi, factored, nonzero
    denominators: list
    psi0: list  # psi(q, 0): must vanish for the Main Result
    notes: list = field(default_factory=list)


def equilibrium_problem(system: ConstrainedSystem) -> EquilibriumProblem:
    spec = system.spec
    subs = spec.parameter_substitution()
    zero_v = {v: 0 for v in system.q_dot}
    accel0 = [sp.cancel(sp.together(e.xreplace(zero_v).xreplace(subs)))
              for e in system.acceleration]
    numerators, denominators = [], []
    for e in accel0:
        num, den = sp.fraction(e)
        numerators.append(num)
        denominators.append(den)
    phi = [sp.expand(e.xreplace(subs)) for e in system.phi]
    psi0 = [sp.simplify(e.xreplace(zero_v).xreplace(subs)) for e in system.psi]
    if smoothness.not_finite_at_rest(accel0 + psi0):
        raise smoothness.undefined_at_rest(system)
    notes = []
    extra = [e for e in psi0 if e != 0]
    if extra:
        notes.append("psi(q, 0) does not vanish identically: the nonholonomic constraints "
                     "restrict the equilibria too, and the Main Result (which assumes "
                     "psi(q, 0) = 0, Eq. 102) does not apply")
    eqs = [sp.factor(e) for e in numerators + phi + extra]
    eqs = [e for e in eqs if e != 0]
    return EquilibriumProblem(system, system.q, accel0, eqs, denominators, psi0, notes)


# --- symbolic -------------------------------------------------------------------------------
def _split_sums_of_squares(eqs: list, q: tuple) -> list:
    """Replace factors like x**2 + y**2 + z**4 (positive sums of even powers of single
    coordinates, whose only real zero is x = y = z = 0) by x, y, z."""
    out = []
    for e in eqs:
        factors = sp.factor_list(e)[1] if e.is_polynomial(*q) else [(e, 1)]
        replaced = False
        for f, _ in factors:
            poly = sp.Poly(f, *q) if f.is_polynomial(*q) else None
            if poly is None or poly.total_degree() == 0:
                continue
            terms = poly.terms()
            if len(terms) > 1 and all(c > 0 for _, c in terms) and all(
                    sum(1 for k in m if k) == 1 and all(k % 2 == 0 for k in m)
                    for m, _ in terms):
                if len(factors) == 1:
                    out.extend(q[i] for i in range(len(q)) if any(m[i] for m, _ in terms))
                    replaced = True
        if not replaced:
            out.append(e)
    return out


def _solve_worker(systems, q, conn):
    try:
        conn.send(("ok", solve_all(systems, q)))
    except Exception as exc:  # sympy raises NotImplementedError and others
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def _solve_in_subprocess(systems, q, timeout: float) -> tuple[list | None, str]:
    """sympy.solve in a separate interpreter (:mod:`.solve_child`), killed at ``timeout``:
    the way to bound the solve's time inside a daemonic process (a Dask worker), where
    multiprocessing may not start children."""
    try:
        done = subprocess.run([sys.executable, "-m", "cdyn.engine.analysis.solve_child",
                               repr(float(timeout))], input=pickle.dumps((systems, q)),
                              capture_output=True, timeout=timeout + SUBPROCESS_STARTUP)
    except subprocess.TimeoutExpired:
        return None, f"symbolic solve exceeded {timeout:g} s; numeric search only"
    try:
        status, value = pickle.loads(done.stdout)
    except Exception:  # no answer: the child died (its stderr says why)
        tail = done.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["no output"]
        return None, f"symbolic solve failed ({tail[0]}); numeric search only"
    if status == "ok":
        return value, ""
    return None, f"symbolic solve failed ({value}); numeric search only"


def solve_symbolic(problem: EquilibriumProblem, timeout: float) -> tuple[list | None, str]:
    """sympy.solve in a forked child with a time limit (in a separate interpreter when this
    process is daemonic). Returns (solutions or None, note). Subsystems of the equations'
    factors with too many isolated solutions for a closed form are left to the numeric
    search (:mod:`.factor_split`); the note says which."""
    eqs = _split_sums_of_squares(problem.equations, problem.q)
    if not eqs:
        return [{}], ""
    systems, skipped = factor_split.plan(eqs, list(problem.q))
    value, note = _solve_systems(systems, problem.q, timeout) if systems else (None, "")
    return value, "; ".join(n for n in (skipped, note) if n)


def _solve_systems(systems, q, timeout: float) -> tuple[list | None, str]:
    if multiprocessing.current_process().daemon:
        return _solve_in_subprocess(systems, q, timeout)
    try:
        ctx = multiprocessing.get_context("fork")
    except ValueError:
        ctx = None
    if ctx is None:
        return solve_all(systems, q), ""
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_solve_worker, args=(systems, q, child), daemon=True)
    proc.start()
    child.close()
    if parent.poll(timeout):
        status, value = parent.recv()
        proc.join(1)
        if status == "ok":
            return value, ""
        return None, f"symbolic solve failed ({value}); numeric search only"
    proc.kill()
    proc.join(1)
    return None, f"symbolic solve exceeded {timeout:g} s; numeric search only"


def _is_real(expr) -> bool:
    return not expr.has(sp.I)


def _off_the_real_axis(solution: dict) -> bool:
    """A constant solution with a coordinate clearly not real (a complex root of x1**7 =
    -8): no real point, decided numerically, since sympy's exact test of im(v) = 0 on such
    radicals can run for minutes."""
    if any(v.free_symbols for v in solution.values()):
        return False
    values = [complex(sp.N(v, 30)) for v in solution.values()]
    return any(abs(z.imag) > 1e-12 * (1 + abs(z)) for z in values)


def _merge_sqrt_branches(solutions: list) -> list[tuple[dict, list, list]]:
    """Group solution dicts; pairs differing only in one key's value e1, e2 whose product
    (k - e1)(k - e2) is free of square roots become one component with that implicit
    equation. Returns [(dict without the merged key, implicit equations, original dicts)]."""
    remaining = list(solutions)
    merged = []
    while remaining:
        first = remaining.pop(0)
        partner = None
        for other in remaining:
            if set(other) != set(first):
                continue
            diff_keys = [k for k in first if sp.simplify(first[k] - other[k]) != 0]
            if len(diff_keys) != 1:
                continue
            k = diff_keys[0]
            product = sp.expand((k - first[k]) * (k - other[k]))
            if not product.has(sp.Pow) or all(
                    p.exp.is_integer for p in product.atoms(sp.Pow)):
                partner = (other, k, product)
                break
        if partner is None:
            merged.append((first, [], [first]))
            continue
        other, k, product = partner
        remaining.remove(other)
        rest = {kk: v for kk, v in first.items() if kk != k}
        merged.append((rest, [product], [first, other]))
    return merged


def _circle(equation, variables) -> tuple | None:
    """(u, v, a, b, r) when equation = 0 is the circle (u - a)^2 + (v - b)^2 = r^2."""
    free = [s for s in variables if s in equation.free_symbols]
    if len(free) != 2:
        return None
    u, v = free
    try:
        poly = sp.Poly(equation, u, v)
    except sp.PolynomialError:
        return None
    if poly.total_degree() != 2:
        return None
    cu2, cv2, cuv = poly.coeff_monomial(u**2), poly.coeff_monomial(v**2), poly.coeff_monomial(u * v)
    if cuv != 0 or cu2 == 0 or sp.simplify(cu2 - cv2) != 0:
        return None
    cu, cv, c0 = poly.coeff_monomial(u), poly.coeff_monomial(v), poly.coeff_monomial(1)
    a, b = -cu / (2 * cu2), -cv / (2 * cu2)
    r2 = sp.simplify(a**2 + b**2 - c0 / cu2)
    if not (r2.is_positive):
        return None
    return u, v, a, b, sp.sqrt(r2)


def components_from_solutions(problem: EquilibriumProblem, solutions: list,
                              bounds: dict) -> list[EquilibriumSet]:
    """Turn sympy solution dicts into real equilibrium components."""
    q = list(problem.q)
    out: list[EquilibriumSet] = []
    real = [s for s in solutions if all(_is_real(v) for v in s.values())]
    for s in solutions:
        if s in real or _off_the_real_axis(s):
            continue
        # A complex family such as {x2: I*x3} still holds real points (x2 = x3 = 0): with
        # every coordinate real, k = v splits into k = re(v) and im(v) = 0.
        eqs = []
        for k, v in s.items():
            eqs.extend([k - sp.re(v), sp.im(v)] if not _is_real(v) else [k - v])
        try:
            for extra in sp.solve([e for e in eqs if e != 0], q, dict=True):
                if all(_is_real(v) for v in extra.values()) and extra not in real:
                    real.append(extra)
        except NotImplementedError:
            continue
    for sol, implicit, originals in _merge_sqrt_branches(real):
        free = [c for c in q if c not in sol]
        if implicit:
            circle = _circle(implicit[0], free)
            if circle is None:  # not a circle: keep the explicit branches
                out.extend(_explicit_component(problem, o, q) for o in originals)
                continue
            u, v, a, b, r = circle
            theta = sp.Symbol(ANGLE, real=True)
            param = {u: a + r * sp.cos(theta), v: b + r * sp.sin(theta)}
            others = [c for c in free if c not in param]
            for c in q:
                if c in sol:
                    param[c] = sp.simplify(sol[c].xreplace(param))
                elif c not in param:
                    param[c] = c
            params = [theta] + others
            equations = [sp.expand(implicit[0])] + [sp.expand(c - sol[c]) for c in q if c in sol]
            ranges = {theta: (0.0, float(2 * sp.pi)), **{c: (None, None) for c in others}}
            out.append(EquilibriumSet("continuum", len(params), params,
                                      {c: param[c] for c in q}, equations, ranges, "symbolic",
                                      "circle" if len(params) == 1 else "surface"))
            continue
        component = _explicit_component(problem, sol, q)
        if component is not None:
            out.append(component)
    return _drop_contained([c for c in out if c is not None])


def _explicit_component(problem: EquilibriumProblem, sol: dict, q: list
                        ) -> EquilibriumSet | None:
    """The component of one solution dict (its free coordinates are the parameters)."""
    free = [c for c in q if c not in sol]
    param = {c: (sol[c] if c in sol else c) for c in q}
    if not _defined(problem, param):
        return None
    equations = [sp.expand(c - sol[c]) for c in q if c in sol]
    dim = len(free)
    kind = "isolated" if dim == 0 else "continuum"
    linear = all(sp.Poly(v, *free).total_degree() <= 1 if free and v.is_polynomial(*free)
                 else not free for v in param.values())
    shape = "point" if dim == 0 else ("line" if dim == 1 and linear else
                                      "curve" if dim == 1 else
                                      "plane" if dim == 2 and linear else "surface")
    ranges = {c: (None, None) for c in free}
    return EquilibriumSet(kind, dim, free, param, equations, ranges, "symbolic", shape)


def _defined(problem: EquilibriumProblem, param: dict) -> bool:
    """False when a denominator of q_ddot vanishes identically on the component (a
    spurious root of the numerators)."""
    for den in problem.denominators:
        value = sp.simplify(den.xreplace(param))
        if value == 0:
            return False
    return True


def _drop_contained(sets: list[EquilibriumSet]) -> list[EquilibriumSet]:
    """Remove isolated points lying on a continuum found too."""
    keep = []
    for s in sets:
        if s.kind == "isolated" and any(
                c.kind == "continuum" and _on_set(c, s.parametrization) for c in sets):
            continue
        keep.append(s)
    return keep


def _on_set(s: EquilibriumSet, point: dict, tol: float = 1e-8, reach: float = 0.0) -> bool:
    """Whether a numeric point lies on the set: within ``tol`` (relative) of its equations,
    or, for an isolated point, within max(tol, reach) of it (``reach`` is a multiple of the
    Gauss-Newton step still left at the numeric root: near a multiple root, least squares
    stops far from it, e.g. at x ~ 1e-4 for the root of x**3)."""
    values = {k: float(v) for k, v in point.items()}
    if s.kind == "isolated":
        scale = 1 + max(abs(float(v)) for v in s.parametrization.values())
        return max(abs(values[k] - float(v)) for k, v in s.parametrization.items()) <= \
            max(DEDUP_TOL * scale, reach)
    for eq in s.equations:
        try:
            if abs(float(eq.xreplace(values))) > tol * (1 + max(abs(v) for v in values.values())):
                return False
        except TypeError:
            return False
    return True


# --- numeric --------------------------------------------------------------------------------
def numeric_roots(problem: EquilibriumProblem, bounds: dict, starts: int, seed: int
                  ) -> tuple[list[np.ndarray], tuple | None]:
    """Multi-start least squares on [q_ddot(q, 0); phi(q); psi(q, 0)] inside the box.

    Returns the distinct roots and the compiled (F, dF/dq) pair (None without equations).
    """
    q = list(problem.q)
    residual_exprs = problem.accel0 + [sp.expand(e.xreplace(problem.system.spec
                                                            .parameter_substitution()))
                                       for e in problem.system.phi]
    residual_exprs += [e for e in problem.psi0 if e != 0]
    if not residual_exprs:
        return [], None
    lo = np.array([bounds.get(str(c), (-DEFAULT_BOUND, DEFAULT_BOUND))[0] for c in q])
    hi = np.array([bounds.get(str(c), (-DEFAULT_BOUND, DEFAULT_BOUND))[1] for c in q])
    rng = np.random.default_rng(seed)
    found: list[np.ndarray] = []
    starts_list = [np.clip(x0, lo, hi) for x0 in
                   [np.zeros(len(q))] + [lo + (hi - lo) * rng.random(len(q))
                                         for _ in range(starts)]]
    try:
        F = multistart.batch_residual(residual_exprs, q)
        ends = list(multistart.least_squares_all(F, np.array(starts_list), lo, hi))

        def fun(x):
            return F(np.asarray(x, dtype=float)[None, :])[0]

        def fjac(x):
            return multistart.jacobian_fd(F, np.asarray(x, dtype=float)[None, :])[0]
    except Exception:  # noqa: BLE001 - an expression numpy cannot take on arrays of points
        fun, fjac = multistart.pointwise_residual(residual_exprs, q)
        ends = [multistart.least_squares_from(fun, fjac, x0, lo, hi) for x0 in starts_list]
    for x in ends:
        if x is None:
            continue
        r = fun(x)
        if not np.all(np.isfinite(r)) or np.max(np.abs(r), initial=0) > ROOT_TOL:
            continue
        if found:  # the roots kept so far, compared all at once (a continuum gives hundreds)
            kept = np.array(found)
            if np.any(np.max(np.abs(kept - x), axis=1) <=
                      DEDUP_TOL * (1 + np.max(np.abs(kept), axis=1))):
                continue
        found.append(x)
    return _merge_multiple_roots(found, (fun, fjac)), (fun, fjac)


def _merge_multiple_roots(found: list[np.ndarray], residual) -> list[np.ndarray]:
    """One root per multiple root: least squares stops far from a multiple root (at x ~
    1e-3 for x**3), on either side, so two roots closer than the Gauss-Newton steps still
    left at them (times MULTIPLE_ROOT_REACH) are one; the root with the shortest step
    stands for the group."""
    steps = np.array([_newton_step(residual, x) for x in found])
    order = sorted(range(len(found)), key=steps.__getitem__)
    points = np.array(found)
    kept: list[int] = []
    for i in order:
        if not kept or not np.any(np.max(np.abs(points[kept] - points[i]), axis=1) <=
                                  MULTIPLE_ROOT_REACH * (steps[i] + steps[kept])):
            kept.append(i)
    return [found[i] for i in sorted(kept)]


def _newton_step(residual, x: np.ndarray) -> float:
    """Length of the minimum-norm Gauss-Newton step left at x (how far x may still be from
    the root it converged to); ``residual`` is the (F, J) pair of :func:`numeric_roots`."""
    fun, fjac = residual
    step, *_ = np.linalg.lstsq(fjac(x), fun(x), rcond=1e-12)
    return float(np.linalg.norm(step))


def numeric_dimension(problem: EquilibriumProblem, x: np.ndarray) -> int:
    """n - rank of the Jacobian of the equilibrium equations at x."""
    q = list(problem.q)
    exprs = problem.accel0 + [e.xreplace(problem.system.spec.parameter_substitution())
                              for e in problem.system.phi]
    J = sp.Matrix(exprs).jacobian(q).xreplace(dict(zip(q, x, strict=True)))
    J = np.array(J.evalf(), dtype=float)
    s = np.linalg.svd(J, compute_uv=False) if J.size else np.zeros(0)
    rank = int((s > 1e-8 * max(1.0, s.max(initial=0.0))).sum())
    return len(q) - rank


def find_equilibria(system: ConstrainedSystem) -> tuple[EquilibriumProblem,
                                                        list[EquilibriumSet], list[str]]:
    """All equilibrium components of an autonomous system (see module docstring)."""
    options = system.spec.equilibria
    problem = equilibrium_problem(system)
    notes = list(problem.notes)
    bounds = options.get("bounds", {})
    solutions, note = solve_symbolic(problem, options.get("symbolic_timeout", SYMBOLIC_TIMEOUT))
    if note:
        notes.append(note)
    sets = components_from_solutions(problem, solutions, bounds) if solutions is not None else []
    roots, residual = numeric_roots(problem, bounds, options.get("starts", NUMERIC_STARTS),
                                    options.get("seed", 0))
    unexplained = [x for x in roots
                   if not any(_on_set(s, dict(zip(problem.q, x, strict=True)), DEDUP_TOL,
                                      MULTIPLE_ROOT_REACH * _newton_step(residual, x))
                              for s in sets)]
    for x in unexplained:
        dim = numeric_dimension(problem, x)
        point = {c: sp.Float(v, 17) for c, v in zip(problem.q, x, strict=True)}
        kind = "isolated" if dim == 0 else "continuum"
        sets.append(EquilibriumSet(kind, dim, [], point, [], {}, "numeric",
                                   "point" if dim == 0 else "numeric sample"))
    if solutions is not None and unexplained:
        notes.append(f"{len(unexplained)} numeric root(s) not on any symbolic component "
                     "(reported as numeric sets)")
    notes.append(f"numeric check: {len(roots)} distinct root(s) in the search box, "
                 f"{len(roots) - len(unexplained)} on the symbolic components")
    sets, note = merge_double_cover(system.spec, sets, _on_set)
    if note:
        notes.append(note)
    return problem, sets, notes
