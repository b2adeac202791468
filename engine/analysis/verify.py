"""`cdyn equilibria --verify`: evidence by simulation beside each verdict.

For each equilibrium set, base points are chosen (the point; on a one-parameter continuum
one point inside each stretch of its own verdict and each boundary between stretches; else
a point at parameter 0). Each base point q* is perturbed in constraint-consistent ways,
seeded: positions along a random direction (made consistent by the engine's initial-data
projection onto phi = 0), velocities in the null space of A(q*) (random, and along the set's
tangent on a continuum: how a motion drifts along a continuum, z = r t + c), and both; at
two sizes relative to the length scale. Each perturbed state is integrated by the same
engine as `cdyn run` (:func:`~cdyn.engine.run.simulate.simulate`), and the distance of the
motion from q* (positions and time-scaled velocities) is classified by
:mod:`~cdyn.engine.analysis.evidence`.

The horizon is a multiple of the slowest time scale of the linearisation at q*
(1/|Re lam| over the roots off the imaginary axis); in a critical case (no such root: lam^6,
purely imaginary roots) it is the spec's time scale (``simulate.t_end - t_start``), unless
``--verify-horizon`` gives it; the document states which.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np
import sympy as sp

from cdyn.engine.analysis import evidence as ev
from cdyn.engine.analysis.equilibria import EquilibriumSet
from cdyn.engine.analysis.stability import IMAGINARY_AXIS_TOL, StabilityAnalysis
from cdyn.engine.errors import CdynError
from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.run.simulate import simulate
from cdyn.engine.spec.document import Spec
from cdyn.engine.spec.initial_values import with_initial

#: The horizon is this many slowest time scales 1/|Re lam|: an unstable root grows a
#: perturbation by e^10, a stable one damps it by e^-10 (see evidence.LEAVES_RATIO).
HORIZON_MULTIPLE = 10.0
#: A linearisation horizon is capped at this multiple of the spec's time scale (a root
#: barely off the axis would ask for an unbounded run).
HORIZON_CAP_MULTIPLE = 20.0
#: Perturbation sizes, relative to the length scale max(1, |q*|_inf): the small one for
#: each direction, the large one for position and velocity together.
SIZES = (1e-3, 1e-2)
#: Seed of the perturbation directions (with the set's and the base point's index).
DEFAULT_SEED = 0
#: Output samples per run (the distance is classified on them).
SAMPLES = 400
#: A run's horizon is integrated in at least this many stretches, at most the larger
#: number; a motion that has left is not followed beyond the stretch it left in (see
#: Verifier._run and stretch_count).
MIN_STRETCHES, MAX_STRETCHES = 4, 16
#: Relative tolerance of the runs; the absolute one is this times the perturbation.
RUN_RTOL = 1e-9
#: Budget of one run (s of wall time, steps): evidence must stay cheap.
RUN_MAX_WALL_S = 20.0
RUN_MAX_STEPS = 2_000_000
#: A velocity-null-space direction of A is one of singular value below this (relative).
NULL_SPACE_RTOL = 1e-10
#: A region boundary at +-inf: the sample point lies this far (relative, at least 1)
#: beyond the finite end.
UNBOUNDED_OFFSET = 1.0


@dataclass(frozen=True)
class VerifyOptions:
    """What `--verify` was asked.

    Attributes
    ----------
    horizon : float or None
        ``--verify-horizon``: the horizon of every run (None: from the linearisation, or
        the spec's time scale in a critical case).
    seed : int
    """

    horizon: float | None = None
    seed: int = DEFAULT_SEED


@dataclass(frozen=True)
class BasePoint:
    """A point of a set the perturbations start from."""

    label: str  # "point", "region", "boundary", "sample"
    values: dict  # parameter Symbol -> float
    q: np.ndarray  # (n,)
    region: int | None = None


class Verifier:
    """The perturbed runs of one spec (its model derived once, reused by every run)."""

    def __init__(self, spec: Spec, model: NumericModel, analysis: StabilityAnalysis,
                 options: VerifyOptions):
        self.spec, self.model, self.analysis, self.options = spec, model, analysis, options
        self.names = list(spec.coordinates)
        self.t0 = float(spec.simulate.t_start)
        self.spec_scale = float(spec.simulate.t_end) - self.t0

    def verify(self, index: int, s: EquilibriumSet, poly: sp.Expr, regions: list[dict]
               ) -> dict:
        """The ``evidence`` entry of one set (see docs/stability.md)."""
        points = []
        to_set = set_distance(s, self.model.system.q) if s.kind == "continuum" else None
        for k, base in enumerate(base_points(s, regions, self.names)):
            rng = np.random.default_rng([self.options.seed, index, k])
            points.append(self._at(base, s, poly, rng, to_set))
        words = [p["word"] for p in points]
        worst = max(points, key=lambda p: p["max_ratio"] if np.isfinite(p["max_ratio"])
                    else -1.0, default=None)
        set_words = [p["set_word"] for p in points if p["set_word"] is not None]
        return {"word": ev.combine(words),
                "set_word": ev.combine(set_words) if set_words else None,
                "points": points, "seed": self.options.seed,
                "sizes": list(SIZES),
                "runs": sum(len(p["runs"]) for p in points),
                "max_ratio": worst["max_ratio"] if worst else None,
                "growth": worst["growth"] if worst else ""}

    def _at(self, base: BasePoint, s: EquilibriumSet, poly: sp.Expr,
            rng: np.random.Generator, to_set) -> dict:
        roots = self.analysis.verdict_at(poly, base.values).nonzero_roots
        horizon, source, tau = self._horizon(roots)
        stretches = stretch_count(horizon, roots)
        runs = []
        for size, direction, dq, dv in perturbations(self.model, base, s, tau, rng):
            runs.append({"direction": direction, "size": size,
                         **self._run(base.q, dq, dv, tau, horizon / stretches, stretches,
                                     size, to_set)})
        best = max((r for r in runs if r["word"] != ev.NO_EVIDENCE),
                   key=lambda r: r["max_ratio"], default=None)
        return {"label": base.label, "region": base.region,
                "where": {c: float(v) for c, v in zip(self.names, base.q, strict=True)},
                "parameters": {str(k): float(v) for k, v in base.values.items()},
                "horizon": horizon, "horizon_source": source, "time_scale": tau,
                "word": ev.combine([r["word"] for r in runs]),
                "max_ratio": best["max_ratio"] if best else float("nan"),
                "final_ratio": best["final_ratio"] if best else float("nan"),
                "growth": best["growth"] if best else "",
                "set_word": (ev.combine([r["set_word"] for r in runs]) if to_set else None),
                "runs": runs}

    def _horizon(self, roots) -> tuple[float, str, float]:
        """(horizon, where it came from, the velocity time scale tau of the distance)."""
        mags = [abs(r) for r in roots if abs(r) > 0]
        # The fastest time scale weighs the velocities: a root near zero (a numerically
        # found point's rounding gave 1.4e-8 i) would weigh them by 1e8.
        tau = 1.0 / max(mags) if mags else 1.0
        off_axis = [abs(r.real) for r in roots
                    if abs(r.real) > IMAGINARY_AXIS_TOL * (1 + abs(r))]
        if self.options.horizon is not None:
            return float(self.options.horizon), "--verify-horizon", tau
        if off_axis:
            slow = 1.0 / min(off_axis)
            horizon = HORIZON_MULTIPLE * slow
            source = (f"linearisation: {HORIZON_MULTIPLE:g} x the slowest time scale "
                      f"1/|Re lam| = {slow:.4g}")
            cap = HORIZON_CAP_MULTIPLE * self.spec_scale
            if horizon > cap:
                horizon, source = cap, source + f", capped at {HORIZON_CAP_MULTIPLE:g} x " \
                                               "simulate.t_end - t_start"
            return horizon, source, tau
        return self.spec_scale, ("critical case (no root off the imaginary axis): the spec's "
                                 "time scale simulate.t_end - t_start"), tau

    def _run(self, q_star: np.ndarray, dq: np.ndarray, dv: np.ndarray, tau: float,
             span: float, stretches: int, size: float, to_set) -> dict:
        """One perturbed run: its evidence (from the base point and, for a continuum, from
        the set), status and the projected initial distance.

        The horizon is run in ``stretches`` stretches of ``span`` (:func:`stretch_count`),
        each from the state the last one ended in (the system is autonomous). A motion
        that has left (the point, and the set on a continuum) by the end of a stretch is
        not followed further: its word
        cannot change, and beyond that it is headed into the nonlinear regime, where a
        motion such as x'' = x**3 blows up in finite time and the failed run costs
        seconds of diagnosis."""
        q0, v0 = q_star + dq, dv
        t_all, q_all, v_all = [], [], []
        status, message, t_reached = "ok", "", self.t0
        for k in range(stretches):
            spec = self._perturbed_spec(q0, v0, span, size, stretches)
            self.model = _with_spec(self.model, spec)
            try:
                sim = simulate(spec, model=self.model)
            except CdynError as exc:
                status, message = "not started", str(exc).splitlines()[0]
                break
            if sim.library is not None:
                # The next runs load this library by its key instead of hashing the
                # model's expressions again to find it (only the initial data change).
                self.model.library_key = sim.library
            try:
                t = np.asarray(sim.data["t"], dtype=float)
                q = np.asarray(sim.data["q"], dtype=float)
                q_dot = np.asarray(sim.data["q_dot"], dtype=float)
                status, message = sim.traj.status, sim.traj.message
                reached = t <= float(sim.traj.t_last)
            finally:
                sim.close()
            offset = k * span
            first = 0 if k == 0 else 1  # a stretch starts where the last one ended
            t_all.append(t[reached][first:] + offset)
            q_all.append(q[reached][first:])
            v_all.append(q_dot[reached][first:])
            t_reached = float(t[reached][-1]) + offset if reached.any() else t_reached
            if status != "ok" or not reached.any():
                break
            if self._has_left(np.concatenate(q_all), np.concatenate(v_all), q_star, tau,
                              to_set):
                break
            q0, v0 = q[reached][-1], q_dot[reached][-1]
        return self._evidence(t_all, q_all, v_all, q_star, tau, to_set, status, message,
                              t_reached)

    @staticmethod
    def _has_left(q, q_dot, q_star, tau, to_set) -> bool:
        """Whether the motion so far has left the point (and the set, on a continuum)."""
        d = distance(q, q_dot, q_star, tau)
        if not (len(d) and d[0] > 0 and np.nanmax(d) > ev.LEAVES_RATIO * d[0]):
            return False
        if to_set is None:
            return True
        d_set = np.sqrt(to_set(q) ** 2 + tau**2 * np.sum(q_dot**2, axis=1))
        return bool(np.nanmax(d_set) > ev.LEAVES_RATIO * d[0])

    def _evidence(self, t_all, q_all, v_all, q_star, tau, to_set, status, message,
                  t_reached) -> dict:
        """The entry of one run from its samples (stretches concatenated)."""
        if not t_all:
            return {**ev.RunEvidence(ev.NO_EVIDENCE, "", float("nan"),
                                     float("nan")).to_json(),
                    "set_word": ev.NO_EVIDENCE if to_set else None,
                    "status": status, "message": message,
                    "t_reached": self.t0, "initial_distance": float("nan")}
        t, q, q_dot = (np.concatenate(a) for a in (t_all, q_all, v_all))
        d = distance(q, q_dot, q_star, tau)
        found = ev.classify_growth(t, d)
        set_fields = {"set_word": None}
        if to_set is not None and len(d):
            d_set = np.sqrt(to_set(q) ** 2 + tau**2 * np.sum(q_dot**2, axis=1))
            near = ev.classify_growth(t, d_set, float(d[0]))
            set_fields = {"set_word": near.word, "set_max_ratio": near.max_ratio,
                          "set_final_ratio": near.final_ratio}
        return {**found.to_json(), **set_fields, "status": status,
                "message": message if status != "ok" else "", "t_reached": t_reached,
                "initial_distance": float(d[0]) if len(d) else float("nan")}

    def _perturbed_spec(self, q0: np.ndarray, q_dot0: np.ndarray, span: float,
                        size: float, stretches: int) -> Spec:
        """The spec with the perturbed initial data (every value given; the engine projects
        them onto the constraints), run over ``span``, output/tolerances for evidence."""
        spec = self.spec
        scale = length_scale(q0)
        values = {f"q.{c}": (float(v), False) for c, v in zip(self.names, q0, strict=True)}
        values.update({f"q_dot.{c}": (float(v), False)
                       for c, v in zip(self.names, q_dot0, strict=True)})
        simulate_options = dataclasses.replace(
            spec.simulate, t_end=self.t0 + span, rtol=RUN_RTOL,
            atol=RUN_RTOL * size * scale, max_wall_time=RUN_MAX_WALL_S,
            max_steps=RUN_MAX_STEPS)
        output = dataclasses.replace(spec.output, samples=SAMPLES // stretches + 1, every=None,
                                     times=None, include=())
        return dataclasses.replace(with_initial(spec, values, project=True),
                                   simulate=simulate_options, output=output)


def stretch_count(horizon: float, roots) -> int:
    """How many stretches the horizon is run in: enough that the fastest unstable root
    (largest Re lam > 0) grows a perturbation by at most LEAVES_RATIO over one stretch,
    so a motion is stopped soon after it has left; between MIN_ and MAX_STRETCHES."""
    rates = [r.real for r in roots if r.real > IMAGINARY_AXIS_TOL * (1 + abs(r))]
    if not rates:
        return MIN_STRETCHES
    needed = int(np.ceil(horizon * max(rates) / np.log(ev.LEAVES_RATIO)))
    return int(min(MAX_STRETCHES, max(MIN_STRETCHES, needed)))


def _with_spec(model: NumericModel, spec: Spec) -> NumericModel:
    """``model`` reading its initial data from ``spec`` (same equations, so the derived and
    compiled functions, cached on the model, are shared instead of derived again)."""
    out = copy.copy(model)
    out.system = copy.copy(model.system)
    out.system.spec = spec
    return out


def set_distance(s: EquilibriumSet, q_symbols) -> callable | None:
    """The distance of positions (rows, shape (k, n)) from the set, to first order:
    |J^+ E(q)| for the set's equations E = 0 (None for a set without equations).

    Lambdified once per set; the returned function evaluates all k samples at once."""
    if not s.equations:
        return None
    q_symbols = list(q_symbols)
    E = sp.Matrix(list(s.equations))
    J = E.jacobian(q_symbols)
    f = sp.lambdify([q_symbols], [list(E), J.tolist()], modules="numpy")
    k, n = J.shape

    def distance_to_set(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        e, j = f(q.T)
        e = np.stack([np.broadcast_to(np.asarray(v, dtype=float), len(q)) for v in e],
                     axis=1)  # (samples, k)
        j = np.stack([np.stack([np.broadcast_to(np.asarray(v, dtype=float), len(q))
                                for v in row], axis=1) for row in j], axis=1)  # (s, k, n)
        step = np.linalg.pinv(j.reshape(len(q), k, n)) @ e[:, :, None]
        return np.linalg.norm(step[:, :, 0], axis=1)

    return distance_to_set


def length_scale(q: np.ndarray) -> float:
    """The length the perturbation sizes are relative to: max(1, |q|_inf)."""
    return max(1.0, float(np.max(np.abs(q), initial=0.0)))


def distance(q: np.ndarray, q_dot: np.ndarray, q_star: np.ndarray, tau: float) -> np.ndarray:
    """Distance of each sample (rows of q, q_dot, shape (k, n)) from (q*, 0):
    sqrt(|q - q*|^2 + tau^2 |q_dot|^2), velocities in lengths by the time scale tau."""
    return np.sqrt(np.sum((q - q_star) ** 2, axis=1) + tau**2 * np.sum(q_dot**2, axis=1))


def base_points(s: EquilibriumSet, regions: list[dict], names: list[str]) -> list[BasePoint]:
    """The points of ``s`` to perturb (see module docstring); points that do not evaluate
    to real numbers are left out."""
    params = list(s.parameters)
    if not params:
        return [p for p in [_point(s, {}, "point", None, names)] if p is not None]
    if len(params) == 1 and regions:
        (par,) = params
        found: list[BasePoint | None] = []
        edges = set()
        for i, r in enumerate(regions):
            lo, hi = r["from"], r["to"]
            if lo is None and hi is None:
                x = 0.0
            elif lo is None:
                x = hi - UNBOUNDED_OFFSET * max(1.0, abs(hi))
            elif hi is None:
                x = lo + UNBOUNDED_OFFSET * max(1.0, abs(lo))
            else:
                x = 0.5 * (lo + hi)
            found.append(_point(s, {par: x}, "region", i, names))
            edges.update(e for e in (lo, hi) if e is not None)
        found.extend(_point(s, {par: e}, "boundary", None, names) for e in sorted(edges))
        return [p for p in found if p is not None]
    for value in (0.0, 1.0, 0.5):
        p = _point(s, dict.fromkeys(params, value), "sample", None, names)
        if p is not None:
            return [p]
    return []


def _point(s: EquilibriumSet, values: dict, label: str, region: int | None,
           names: list[str]) -> BasePoint | None:
    """The base point at parameter ``values`` (None where the parametrisation is not real
    and finite there)."""
    by_name = {str(k): v for k, v in s.parametrization.items()}
    q = []
    for c in names:
        expr = sp.S(by_name[c]) if c in by_name else None
        if expr is None:
            return None
        z = complex(sp.N(expr.xreplace(values)))
        if not np.isfinite(z) or abs(z.imag) > 1e-12 * (1 + abs(z)):
            return None
        q.append(z.real)
    return BasePoint(label, values, np.array(q), region)


def perturbations(model: NumericModel, base: BasePoint, s: EquilibriumSet, tau: float,
                  rng: np.random.Generator):
    """(size, direction, dq, dq_dot) of every run at ``base``: at the small size of
    :data:`SIZES`, a position, a velocity (in the null space of A(q*)) and one along the
    set (a continuum's tangent, projected on that null space); at the large size, half
    that position plus half that velocity (whether the word holds beyond the linear
    regime)."""
    n = len(base.q)
    null = velocity_space(model, base.q)
    tangent = _tangent(s, base, null, list(model.coordinates))
    position = _unit(rng.standard_normal(n))
    velocity = _unit(null @ rng.standard_normal(null.shape[1])) if null.shape[1] \
        else np.zeros(n)
    small, large = (size * length_scale(base.q) for size in SIZES)
    yield SIZES[0], "position", small * position, np.zeros(n)
    if null.shape[1]:
        yield SIZES[0], "velocity", np.zeros(n), (small / tau) * velocity
    if tangent is not None:
        yield SIZES[0], "along the set", np.zeros(n), (small / tau) * tangent
    yield SIZES[1], "position and velocity", 0.5 * large * position, \
        0.5 * (large / tau) * velocity


def velocity_space(model: NumericModel, q: np.ndarray) -> np.ndarray:
    """Orthonormal basis (n, k) of the velocities A(q) q_dot = 0 at rest (identity when
    there are no constraints)."""
    n = len(q)
    if not model.m:
        return np.eye(n)
    _, _, A, _ = model.dynamics(0.0, q, np.zeros(n), model.p)
    A = np.asarray(A, dtype=float).reshape(model.m, n)
    _, sv, Vt = np.linalg.svd(A)
    rank = int((sv > NULL_SPACE_RTOL * max(1.0, sv.max(initial=0.0))).sum())
    return Vt[rank:].T


def _tangent(s: EquilibriumSet, base: BasePoint, null: np.ndarray, names: list[str]
             ) -> np.ndarray | None:
    """The unit tangent of a one-parameter continuum at ``base``, projected onto the
    consistent velocities (None for a point, or where it has no consistent part)."""
    if len(base.values) != 1 or not null.shape[1]:
        return None
    (par,) = base.values
    by_name = {str(k): v for k, v in s.parametrization.items()}
    try:
        d = np.array([float(sp.N(sp.diff(sp.S(by_name[c]), par).xreplace(base.values)))
                      for c in names])
    except (KeyError, TypeError, ValueError):
        return None
    d = null @ (null.T @ d)
    norm = float(np.linalg.norm(d))
    return d / norm if norm > NULL_SPACE_RTOL else None


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else v
