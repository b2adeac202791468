"""Consistent initial data: solve, project or check against phi = 0, phi_dot = 0, psi = 0.

Positions first (phi(q, t0) = 0), then velocities ([phi_dot; psi](q0, q_dot, t0) = 0; psi
may be nonlinear in q_dot). Each stage is a damped Newton (Gauss-Newton with the
minimum-norm step and a backtracking line search on the squared residual):

1. solve for the values the spec leaves unspecified, from ``guess`` (or 0);
2. if residuals remain and ``consistency: project``, move *all* values to the nearest
   consistent state in the M-weighted norm and report what moved;
3. with ``consistency: check`` nothing given is changed: residuals beyond ``tolerance``
   are refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine.errors import Problem, SpecError

if TYPE_CHECKING:  # sympy-free at run time (a warm run, engine/warm.py, has no sympy)
    from cdyn.engine.numeric.lambdified import LambdifiedModel

#: Newton iterations per stage before giving up.
NEWTON_MAX_ITER = 100
#: Backtracking halvings of the Newton step before declaring no progress.
LINE_SEARCH_MAX_HALVINGS = 30
#: Newton stops when every residual is below this (absolute, scaled by 1 + |x|).
SOLVE_TOL = 1e-14
#: A mass matrix whose smallest eigenvalue is below this times its largest is singular in
#: double precision (solves with it return rounding noise), though Cholesky may pass on a
#: pivot of rounding size, e.g. a top's M at theta = 0 in Euler angles.
SINGULAR_MASS_RTOL = 1e-14


@dataclass
class InitialState:
    """Result of making initial data consistent.

    Attributes
    ----------
    t0 : float
    q0, q_dot0 : ndarray, shape (n,)
        The consistent state used.
    q_given, q_dot_given : ndarray, shape (n,)
        Values given in the spec (NaN where not given).
    solved : list of str
        Names solved from the constraints (``x1``, ``x1_dot``) with their guesses.
    moved : list of (str, float, float)
        Given values changed by projection: (name, given, used).
    residuals : dict of str to float
        |constraint| at the state used, by constraint field name.
    notes : list of str
        Human-readable account of what was done.
    """

    t0: float
    q0: np.ndarray
    q_dot0: np.ndarray
    q_given: np.ndarray
    q_dot_given: np.ndarray
    solved: list[str] = field(default_factory=list)
    moved: list[tuple[str, float, float]] = field(default_factory=list)
    residuals: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def position_correction(self) -> float:
        d = self.q0 - self.q_given
        return float(np.linalg.norm(np.where(np.isnan(d), 0.0, d)))

    @property
    def velocity_correction(self) -> float:
        d = self.q_dot0 - self.q_dot_given
        return float(np.linalg.norm(np.where(np.isnan(d), 0.0, d)))


def constraint_labels(h: int, u: int) -> tuple[list[str], list[str]]:
    """Field names of the h position-level rows and the h + u velocity-level rows."""
    h_labels = [f"constraints.holonomic[{i}]" for i in range(h)]
    v_labels = [f"d/dt constraints.holonomic[{i}]" for i in range(h)] + [
        f"constraints.nonholonomic[{i}]" for i in range(u)]
    return h_labels, v_labels


def consistent_initial_state(model: LambdifiedModel, p: np.ndarray | None = None
                             ) -> InitialState:
    """Solve, project or check the spec's initial data (see module docstring).

    Raises
    ------
    SpecError
        When the data cannot be made consistent (naming the constraint), or when
        ``consistency: check`` finds residuals above ``tolerance``.
    """
    spec = model.system.spec
    init = spec.initial
    p = model.p if p is None else p
    t0 = spec.simulate.t_start
    names = list(spec.coordinates)
    vnames = [c + "_dot" for c in names]

    q_given = np.array([float(init.q[c]) if c in init.q else np.nan for c in names])
    v_given = np.array([float(init.q_dot[v]) if v in init.q_dot else np.nan for v in vnames])
    guess = {k: float(v) for k, v in init.guess.items()}
    q = np.array([q_given[i] if c in init.q else guess.get(c, 0.0) for i, c in enumerate(names)])
    qd = np.array([v_given[i] if v in init.q_dot else guess.get(v, 0.0)
                   for i, v in enumerate(vnames)])
    state = InitialState(t0, q, qd, q_given, v_given)
    h_labels, v_labels = constraint_labels(model.h, model.u)
    check_only = init.consistency == "check"

    # Positions.
    if model.h:
        free = np.isnan(q_given)
        q = _stage(lambda x: model.phi(t0, x, p), q, free, None, h_labels, spec, state,
                   names, check_only, "q")
    else:
        free = np.isnan(q_given)
        if free.any():
            state.notes.append("unconstrained coordinates not given start at their guess or 0: "
                               + ", ".join(c for c, f in zip(names, free, strict=True) if f))
    M = model.mass_matrix(t0, q, p)
    _check_positive_definite(M, spec, t0, q, names)

    # Velocities (phi_dot and psi at the positions just found).
    free_v = np.isnan(v_given)
    if model.m:
        qd = _stage(lambda v: model.velocity_residual(t0, q, v, p), qd, free_v, M, v_labels,
                    spec, state, vnames, check_only, "q_dot")
    elif free_v.any():
        state.notes.append("velocities not given start at their guess or 0: "
                           + ", ".join(v for v, f in zip(vnames, free_v, strict=True) if f))
    for i, c in enumerate(names):
        if np.isnan(q_given[i]) and model.h == 0:
            state.solved.append(f"{c} = {q[i]:.17g} (not given; unconstrained)")
    state.q0, state.q_dot0 = q, qd
    phi, _ = model.phi(t0, q, p)
    g, _ = model.velocity_residual(t0, q, qd, p)
    state.residuals = {lab: float(abs(r)) for lab, r in zip(h_labels, phi, strict=True)}
    state.residuals.update({lab: float(abs(r)) for lab, r in zip(v_labels, g, strict=True)})
    if check_only:
        bad = {k: r for k, r in state.residuals.items() if r > init.tolerance}
        if bad:
            problems = [Problem("initial", f"violates {k}: residual {r:.3e} > tolerance "
                                f"{init.tolerance:g} (consistency: check)",
                                spec.lines.get("initial")) for k, r in bad.items()]
            raise SpecError(spec.source, problems)
    return state


def _stage(residual, x0, free, metric, labels, spec, state, names, check_only, kind):
    """Solve residual(x) = 0: first over the free entries, then (project) over all."""
    x = x0.copy()
    guesses = {names[i]: x0[i] for i in np.flatnonzero(free)}
    if free.any():
        x, ok, why = _newton(residual, x, free, None)
        for i in np.flatnonzero(free):
            state.solved.append(f"{names[i]} = {x[i]:.17g} (from guess {guesses[names[i]]:g})")
        if ok:
            return x
    else:
        ok, why = _converged(residual(x)[0], x), "given values"
        if ok:
            return x
    tolerance = spec.initial.tolerance
    if check_only:
        if free.any() and not ok and _max_abs(residual(x)[0]) > tolerance:
            _fail_unsolvable(residual, x, labels, spec, why, kind, projected=False)
        return x  # the caller reports residuals against `tolerance`
    # Project: all entries may move, weighted by the mass matrix.
    before = x.copy()
    x, ok = project(residual, x, metric)
    why = "no consistent state nearby (singular constraint Jacobian or no real solution)"
    if not ok and _max_abs(residual(x)[0]) > tolerance:
        _fail_unsolvable(residual, x, labels, spec, why, kind, projected=True)
    for i in range(len(x)):
        if not free[i] and abs(x[i] - before[i]) > 0:
            state.moved.append((names[i], float(before[i]), float(x[i])))
    if state.moved:
        state.notes.append("projected onto the constraints (M-weighted nearest state): "
                           + ", ".join(f"{n} {a:.6g} -> {b:.6g}" for n, a, b in state.moved))
    return x


def _newton(residual, x, free, metric):
    """Damped minimum-norm Newton on the entries where ``free`` is True.

    Returns (x, converged, reason).
    """
    x = x.copy()
    idx = np.flatnonzero(free)
    if metric is not None:
        W = metric[np.ix_(idx, idx)]
        try:
            L = np.linalg.cholesky(W)
        except np.linalg.LinAlgError:
            L = np.eye(len(idx))
    else:
        L = np.eye(len(idx))
    F, J = residual(x)
    if not np.all(np.isfinite(F)):
        return x, False, "the constraints are not finite at the starting values"
    for _ in range(NEWTON_MAX_ITER):
        if _converged(F, x):
            return x, True, ""
        Jf = J[:, idx]
        if not np.all(np.isfinite(Jf)):
            return x, False, "the constraint Jacobian is not finite"
        # Minimum M-norm step: change of variables y = L^T dx.
        B = np.linalg.solve(L, Jf.T).T  # Jf L^{-T}
        y, *_ = np.linalg.lstsq(B, -F, rcond=None)
        dx = np.linalg.solve(L.T, y)
        if not np.any(dx):
            return x, False, "the constraint Jacobian is singular here"
        norm0 = F @ F
        step = 1.0
        for _ in range(LINE_SEARCH_MAX_HALVINGS):
            trial = x.copy()
            trial[idx] += step * dx
            F_new, J_new = residual(trial)
            if np.all(np.isfinite(F_new)) and F_new @ F_new < norm0:
                break
            step /= 2
        else:
            return x, False, "Newton made no progress (no real solution nearby, or a " \
                "singular constraint Jacobian)"
        x, F, J = trial, F_new, J_new
    if _converged(F, x):
        return x, True, ""
    return x, False, f"Newton did not converge in {NEWTON_MAX_ITER} iterations"


#: Gauss-Newton iterations of a projection (one is usually enough near the manifold).
PROJECTION_MAX_ITER = 50


def project(residual, x: np.ndarray, metric: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """Nearest zero of ``residual`` to x in the ``metric``-weighted norm.

    Solves min ||y - x||_W subject to F(y) = 0 by repeated linearization about the current
    iterate y_k while measuring the distance from x itself:
    y_{k+1} = x - W^{-1} J^T (J W^{-1} J^T)^+ (F(y_k) + J (x - y_k)), J = dF/dx(y_k).
    Its fixed points satisfy the optimality (KKT) conditions, so the result is the nearest
    point, not just some point on the manifold. A state already close to the manifold lands
    on it to rounding error in one or two iterations.

    Parameters
    ----------
    residual : callable x -> (F (k,), dF/dx (k, len(x)))
    x : ndarray
    metric : ndarray (len(x), len(x)), optional
        Positive definite weight W (the mass matrix); identity when None.

    Returns
    -------
    (x_projected, converged)
    """
    L = None
    if metric is not None:
        try:
            L = np.linalg.cholesky(metric)
        except np.linalg.LinAlgError:
            L = None
    x0 = np.array(x, dtype=float)
    y = x0.copy()
    F, J = residual(y)
    scale = 1.0 + _max_abs(x0)
    for _ in range(PROJECTION_MAX_ITER):
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(J))):
            break
        B = J if L is None else np.linalg.solve(L, J.T).T
        target = F + J @ (x0 - y)
        w, *_ = np.linalg.lstsq(B, target, rcond=None)
        step = w if L is None else np.linalg.solve(L.T, w)
        y_new = x0 - step
        F_new, J_new = residual(y_new)
        moved = _max_abs(y_new - y)
        y, F, J = y_new, F_new, J_new
        if moved <= 4 * np.finfo(float).eps * scale:
            break
    ok = bool(np.all(np.isfinite(F)) and _max_abs(F) <= 1e-10 * scale)
    if not ok:  # far from the manifold or strongly curved: fall back to damped Newton
        y, ok, _ = _newton(residual, x0, np.ones(len(x0), dtype=bool), metric)
    return y, ok


def _converged(F, x) -> bool:
    return bool(_max_abs(F) <= SOLVE_TOL * (1.0 + _max_abs(x)) * 100)


def _max_abs(F) -> float:
    return float(np.max(np.abs(F))) if len(F) else 0.0


def _fail_unsolvable(residual, x, labels, spec, why, kind, projected):
    F, _ = residual(x)
    worst = int(np.argmax(np.abs(F)))
    action = "projected onto" if projected else "solved from"
    what = "positions" if kind == "q" else "velocities"
    raise SpecError(spec.source, [Problem(
        "initial", f"{what} cannot be {action} {labels[worst]} (residual {abs(F[worst]):.3e}): "
        f"{why}; give other values or a `guess`", spec.lines.get("initial"))])


def _check_positive_definite(M, spec, t0, q, names):
    eigs = np.linalg.eigvalsh((M + M.T) / 2)
    if eigs.size and not eigs.min() > SINGULAR_MASS_RTOL * max(eigs.max(), 0.0):
        eig = eigs.min()
        where = ", ".join(f"{c}={v:.6g}" for c, v in zip(names, q, strict=True))
        # A kinetic energy's M = d2T/dq_dot2 is reported at the field the user wrote.
        field = "mass" if spec.kinetic_energy is None else "kinetic_energy"
        what = ("mass matrix" if spec.kinetic_energy is None else
                "kinetic energy (its M = d2T/dq_dot dq_dot)")
        raise SpecError(spec.source, [Problem(
            field, f"{what} is not positive definite at the initial state t={t0:g}, "
            f"{where} (smallest eigenvalue {eig:.3e})", spec.lines.get(field))]) from None
