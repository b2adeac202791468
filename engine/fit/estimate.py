"""Weighted least squares of a spec's free parameters against measurements.

The residual of column c at data time t_i is (model_c(t_i; theta) - data_c,i) / sigma_c
over the values present; its Jacobian is the model's derivative at the data times from
one sensitivity run per evaluation (:mod:`cdyn.engine.run.sensitivity`: the run samples
exactly the data times). scipy's ``least_squares`` (trust-region reflective, bounds)
minimises the sum of squares from each start; the best start wins.

Noise levels: a column whose sigma is not given gets one estimated from the residuals: a
first fit weighs each such column by its data's spread, then sigma_c is the RMS of its
residuals (with the degrees of freedom the fit used, N / (N - k)), and a second fit from
the first's optimum uses those weights. The covariance is (J^T J)^-1 at the optimum,
times the residual variance s^2 = sum r^2 / (N - k) when any sigma was estimated.

Identifiability is judged on the Jacobian in log-parameters (each column times its
parameter: relative changes, free of units): when its smallest singular value is below
:data:`IDENTIFIABILITY_RCOND` of its largest, the data cannot tell the parameters apart
along the right singular vector v of that value, and the combination the data do see is
named (two parameters moving together: their ratio, e.g. k/m of an undamped oscillator).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from cdyn.engine.errors import NumericalError, SpecError, UsageError
from cdyn.engine.fit.data import Measurements
from cdyn.engine.fit.observables import Observables

#: Rank cut-off of the log-parameter Jacobian: below this ratio of its singular values
#: the data do not determine that direction (a tight run's sensitivities are accurate to
#: ~1e-9 relative, so an exactly unidentifiable direction lands far below it, while a
#: merely weakly determined one, with a large standard error, stays above it).
IDENTIFIABILITY_RCOND = 1e-6
#: Entries of the null direction v smaller than this are left out of its name.
NULL_ENTRY_MIN = 0.05
#: Seed of the extra starts (a fit is reproducible).
STARTS_SEED = 0
#: Spread of a start drawn around an unbounded parameter: theta * exp(N(0, this)).
START_LOG_SPREAD = 0.5


@dataclass
class FitOutcome:
    """What a fit found (see the module). ``standard_errors`` holds None for a parameter
    the data do not determine (not identifiable)."""

    free: list[str]
    estimates: dict[str, float]
    standard_errors: dict[str, float | None]
    correlation: list[list[float]]
    residual_rms: dict[str, float]
    identifiable: bool
    converged: bool
    condition: float
    combination: str
    sigma: dict[str, float]
    sigma_estimated: list[str]
    message: str
    n_observations: int
    n_evaluations: int
    starts: int
    fit_s: float
    t: np.ndarray
    columns: list[str]
    data: np.ndarray
    fitted: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def as_json(self) -> dict:
        """The ``--json`` document: exactly estimates, standard_errors, correlation,
        residual_rms, identifiable, converged."""
        return {"estimates": self.estimates, "standard_errors": self.standard_errors,
                "correlation": self.correlation, "residual_rms": self.residual_rms,
                "identifiable": self.identifiable, "converged": self.converged}


class FitProblem:
    """The residuals and Jacobian of a fit (see the module).

    Parameters
    ----------
    spec : Spec
    model : LambdifiedModel
        Derived once; each evaluation sets its parameter vector.
    data : Measurements
    free : list of str
    """

    def __init__(self, spec, model, data: Measurements, free: list[str]):
        from cdyn.engine.run.request import RunRequest
        from cdyn.engine.spec.options import OutputOptions

        self.model, self.data, self.free = model, data, list(free)
        self.index = [model.parameter_names.index(k) for k in free]
        self.p0 = model.p.copy()
        self.spec = dataclasses.replace(spec, output=OutputOptions(
            samples=None, every=None, times=tuple(float(t) for t in data.t), include=()))
        t_end = float(data.t[-1]) if data.t[-1] > spec.simulate.t_start else None
        # the spec's backend (auto: the C drivers integrate the sensitivities where a
        # compiler is found; the sensitivity library is built once and cached)
        self.request = RunRequest(t_end=t_end, sensitivities=",".join(free))
        self.observables = Observables(spec, model.parameter_names, data.columns, free)
        from cdyn.engine.numeric.parameter_chain import ParameterChain

        self.chain = ParameterChain(spec, model.parameter_names)
        G = self.chain.initial_matrix(self.chain.matrix(self.free, self.p0), self.p0)
        moved = [f"initial.{g}.{c}" for (g, c) in self.chain.initial_exprs
                 if G[list(spec.coordinates).index(c) + (model.n if g == "q_dot" else 0)]
                 .any()]
        if moved:
            raise UsageError(f"--free: {', '.join(moved)} depend on the fitted parameters "
                             "(expressions of them): the fit holds the initial state's given "
                             "values fixed; write them as numbers, or fit others")
        self.mask = np.isfinite(data.values)
        self.n_evaluations = 0
        self._last: tuple | None = None

    def model_at(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (M, C), derivatives (M, C, k)) of the model at ``theta``."""
        theta = np.asarray(theta, dtype=float)
        if self._last is not None and np.array_equal(self._last[0], theta):
            return self._last[1], self._last[2]
        from cdyn.engine.run.simulate import simulate

        # parameters written as expressions of a free one follow it, as with --set
        p = self.chain.with_values(self.p0, dict(zip(self.free, theta.tolist(), strict=True)))
        self.model.p = p
        try:
            sim = simulate(self.spec, self.request, model=self.model)
        except SpecError as exc:  # e.g. M not positive definite at these values
            raise NumericalError(f"fit: cannot run at {_assignment(self.free, theta)} "
                                 f"(bound the parameters with --bound): "
                                 f"{exc.problems[0].message}") from None
        self.n_evaluations += 1
        if sim.traj.status != "ok":
            raise NumericalError(f"fit: the run at {_assignment(self.free, theta)} "
                                 f"failed: {sim.traj.message}")
        values, D = self.observables.evaluate(
            np.asarray(sim.data["t"]), np.asarray(sim.data["q"]),
            np.asarray(sim.data["q_dot"]), sim.data["sensitivities"], p,
            self.chain.matrix(self.free, p))
        self._last = (theta.copy(), values, D)
        return values, D

    def residuals(self, theta, sigma: np.ndarray) -> np.ndarray:
        values, _ = self.model_at(theta)
        return ((values - self.data.values) / sigma)[self.mask]

    def jacobian(self, theta, sigma: np.ndarray) -> np.ndarray:
        _, D = self.model_at(theta)
        return (D / sigma[None, :, None])[self.mask]


def fit(spec, model, data: Measurements, free: list[str], sigma: dict[str, float],
        bounds: dict[str, tuple[float, float]], starts: int = 1) -> FitOutcome:
    """Fit ``free`` to ``data`` (see the module).

    Parameters
    ----------
    sigma : dict of str to float
        Noise level of some columns (the others are estimated).
    bounds : dict of str to (float, float)
        Bounds of some free parameters (the others are unbounded).
    starts : int
        Starts: the spec's values, then seeded draws (in the bounds, else around them).

    Raises
    ------
    UsageError
        Bad free names, sigma columns, bounds.
    NumericalError
        A run of the fit failed.
    """
    from scipy.optimize import least_squares

    started = time.perf_counter()
    _check_inputs(model, data, free, sigma, bounds, starts)
    problem = FitProblem(spec, model, data, free)
    lo = np.array([bounds.get(k, (-np.inf, np.inf))[0] for k in free])
    hi = np.array([bounds.get(k, (-np.inf, np.inf))[1] for k in free])
    theta0 = model.p[problem.index].copy()
    estimated = [c for c in data.columns if c not in sigma]
    spread = np.array([float(np.nanstd(data.values[:, j])) or 1.0
                       for j in range(len(data.columns))])
    weights = np.array([sigma.get(c, spread[j]) for j, c in enumerate(data.columns)])

    def solve(x0, w):
        # Steps scaled by the start's magnitudes (relative changes), not by the Jacobian:
        # along a direction the data do not see, Jacobian scaling makes the step
        # unbounded and the optimiser wanders off (to m -> 0 of an undamped oscillator).
        scale = np.where(x0 != 0, np.abs(x0), 1.0)
        return least_squares(problem.residuals, x0, jac=problem.jacobian, bounds=(lo, hi),
                             method="trf", x_scale=scale, args=(w,))

    best = None
    for x0 in _starts(theta0, lo, hi, starts):
        found = solve(x0, weights)
        if best is None or found.cost < best.cost:
            best = found
    n_obs = int(problem.mask.sum())
    k = len(free)
    if estimated:
        raw = (problem.model_at(best.x)[0] - data.values)
        dof = max(n_obs - k, 1)
        for j, c in enumerate(data.columns):
            if c in estimated:
                r = raw[:, j][problem.mask[:, j]]
                weights[j] = math.sqrt(float(np.sum(r**2)) / len(r) * n_obs / dof) or 1.0
        best = solve(best.x, weights)
    theta = best.x
    J = problem.jacobian(theta, weights)
    r = problem.residuals(theta, weights)
    s2 = float(r @ r) / max(n_obs - k, 1) if estimated else 1.0
    stats = _statistics(J, theta, s2, free)
    values = problem.model_at(theta)[0]
    rms = {c: float(np.sqrt(np.mean((values[:, j] - data.values[:, j])[
        problem.mask[:, j]] ** 2))) for j, c in enumerate(data.columns)}
    model.p = problem.p0
    warnings = []
    if not stats["identifiable"]:
        warnings.append(f"not identifiable: {stats['combination']}")
    return FitOutcome(
        free=list(free), estimates={n: float(v) for n, v in zip(free, theta, strict=True)},
        standard_errors=stats["se"], correlation=stats["correlation"], residual_rms=rms,
        identifiable=stats["identifiable"], converged=bool(best.success),
        condition=stats["condition"], combination=stats["combination"],
        sigma={c: float(w) for c, w in zip(data.columns, weights, strict=True)},
        sigma_estimated=estimated, message=str(best.message), n_observations=n_obs,
        n_evaluations=problem.n_evaluations, starts=starts,
        fit_s=time.perf_counter() - started, t=data.t, columns=list(data.columns),
        data=data.values, fitted=values, warnings=warnings)


def _statistics(J: np.ndarray, theta: np.ndarray, s2: float, free: list[str]) -> dict:
    """Standard errors, correlation, condition and identifiability from J (see the
    module)."""
    k = len(free)
    scale = np.where(theta != 0, np.abs(theta), 1.0)
    J_log = J * scale
    U, s, Vt = np.linalg.svd(J_log, full_matrices=False)
    ratio = s / s.max() if s.size and s.max() > 0 else np.zeros(k)
    keep = ratio > IDENTIFIABILITY_RCOND
    identifiable = bool(keep.all())
    cov_log = (Vt[keep].T / s[keep] ** 2) @ Vt[keep] * s2
    cov = cov_log * np.outer(scale, scale)
    se_all = np.sqrt(np.maximum(np.diag(cov), 0.0))
    null = Vt[~keep]
    unseen = np.any(np.abs(null) > NULL_ENTRY_MIN, axis=0) if len(null) else np.zeros(k, bool)
    se = {n: (None if unseen[j] else float(se_all[j])) for j, n in enumerate(free)}
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se_all, se_all)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    for j in range(k):  # an unseen direction: the parameters in it move together
        for i in range(k):
            if i != j and unseen[i] and unseen[j] and len(null):
                corr[i, j] = float(np.sign(null[0, i] * null[0, j]))
    JTJ = J.T @ J
    condition = float(np.linalg.cond(JTJ)) if k else 1.0
    combination = "" if identifiable else _combination(null, free)
    return {"se": se, "correlation": [[float(x) for x in row] for row in corr],
            "identifiable": identifiable, "condition": condition,
            "combination": combination}


def _combination(null: np.ndarray, free: list[str]) -> str:
    """Words for the unseen direction(s) ``null`` (rows: unit vectors in log-parameters):
    what changes leave the data unchanged, and what the data do see."""
    parts = []
    for v in null:
        v = v / v[np.argmax(np.abs(v))]
        involved = [j for j in range(len(v)) if abs(v[j]) > NULL_ENTRY_MIN]
        moving = " and ".join(free[j] for j in involved)
        if len(involved) == 2:
            a, b = involved
            # along v: d ln theta_a = v_a, d ln theta_b = v_b; theta_b^(v_a) / theta_a^(v_b)
            # is unchanged (or the product, when they move opposite ways)
            ea, eb = abs(v[a]), abs(v[b])
            if math.isclose(ea, eb, rel_tol=0.05):
                seen = f"{free[b]}/{free[a]}" if v[a] * v[b] > 0 else f"{free[a]}*{free[b]}"
            else:
                op = "/" if v[a] * v[b] > 0 else "*"
                seen = f"{free[b]}^{ea:.2g}{op}{free[a]}^{eb:.2g}"
            parts.append(f"the data see only the combination {seen}: scaling {moving} "
                         "together leaves the fit unchanged")
        else:
            direction = ", ".join(f"{free[j]} {v[j]:+.2f}" for j in involved)
            parts.append(f"changing {moving} together along the relative direction "
                         f"({direction}) leaves the fit unchanged")
    return "; ".join(parts)


def _starts(theta0: np.ndarray, lo: np.ndarray, hi: np.ndarray, starts: int):
    """The start points: ``theta0`` (moved into the bounds), then seeded draws."""
    inside = np.clip(theta0, lo, hi)
    span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
    inside = np.where((inside <= lo) & (span > 0), lo + 1e-3 * span, inside)
    inside = np.where((inside >= hi) & (span > 0), hi - 1e-3 * span, inside)
    yield inside
    rng = np.random.default_rng(STARTS_SEED)
    for _ in range(starts - 1):
        draw = inside * np.exp(rng.normal(0.0, START_LOG_SPREAD, len(inside)))
        bounded = np.isfinite(lo) & np.isfinite(hi)
        positive = bounded & (lo > 0)
        uniform = lo + rng.uniform(0.0, 1.0, len(inside)) * np.where(bounded, hi - lo, 0)
        logu = np.exp(np.log(np.where(positive, lo, 1.0)) + rng.uniform(
            0.0, 1.0, len(inside)) * np.log(np.where(positive, hi / np.where(
                positive, lo, 1.0), 1.0)))
        draw = np.where(positive, logu, np.where(bounded, uniform, draw))
        yield np.clip(draw, lo, hi)


def _check_inputs(model, data, free, sigma, bounds, starts) -> None:
    names = model.parameter_names
    for k in free:
        if k not in names:
            raise UsageError(f"--free: '{k}' is no parameter (parameters: "
                             f"{', '.join(names)})")
    if not free or len(set(free)) != len(free):
        raise UsageError("--free: name each fitted parameter once")
    for c, s in sigma.items():
        if c not in data.columns:
            raise UsageError(f"--sigma: '{c}' is no column of the data (columns: "
                             f"{', '.join(data.columns)})")
        if not (s > 0 and math.isfinite(s)):
            raise UsageError(f"--sigma: {c}: must be a positive number, got {s:g}")
    for k, (a, b) in bounds.items():
        if k not in free:
            raise UsageError(f"--bound: '{k}' is not fitted (--free {','.join(free)})")
        if not a < b:
            raise UsageError(f"--bound: {k}: the lower bound {a:g} is not below the upper "
                             f"{b:g}")
    if starts < 1:
        raise UsageError(f"--starts: must be at least 1, got {starts}")
    if int(np.isfinite(data.values).sum()) <= len(free):
        raise UsageError(f"--data: {int(np.isfinite(data.values).sum())} values cannot "
                         f"determine {len(free)} parameters")


def _assignment(names, values) -> str:
    return ", ".join(f"{n}={v:.10g}" for n, v in zip(names, values, strict=True))
