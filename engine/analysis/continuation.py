"""``cdyn continue``: every equilibrium branch of a spec over a parameter range, with the
verdicts along it and its special points.

Starts: every set that the equilibria search (:func:`.equilibria.find_equilibria`) finds at
START, then those at STOP not on a branch already traced (sets that appear inside the range
through a fold pair reach STOP; a pair that appears and disappears inside the range is not
found). An isolated point starts one branch (towards STOP from START, towards START from
STOP); a continuum at fixed p is followed through one representative point (its sample
point, its directions pinned: :mod:`.branches`), and a note says so. Starts outside the
spec's ``equilibria.bounds`` are left out; a branch may leave the box. At each branch point
found, the branches through it along the second null vector are followed both ways.

The document::

    {"parameter": NAME,
     "branches": [{"points": [{"p", "q": {...}, "eigenvalues": [[re, im], ...],
                               "verdict"}], "verdict_changes": [{"p", "q", "from", "to"}]}],
     "special_points": [{"kind": "fold"|"branch_point"|"hopf"|"flutter", "p", "q",
                         "frequency"}],
     "notes": [...]}

``eigenvalues`` are the 2n roots of Eq. (125) (2m of them zero), ``frequency`` the |Im lam|
of a Hopf pair or of the pairs that merge at a flutter point (None for a fold or a branch
point). Located special points and verdict changes are also points of their branch.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import sympy as sp

from cdyn.engine.analysis.branches import Branch, Tracer
from cdyn.engine.analysis.continuation_model import ContinuationModel
from cdyn.engine.analysis.special_points import Locator, PointData, _det, point_data
from cdyn.engine.errors import UsageError

#: Default number of steps across the range (the largest step is |STOP - START| / this).
STEPS_ACROSS = 200
#: Default largest number of points of one branch.
MAX_POINTS = 20000
#: The smallest step, relative to the largest.
MIN_STEP = 1e-7
#: A start within this (relative to the largest step) of a traced branch is on it.
SAME_BRANCH = 1e-5
#: Two special points of one kind within this (relative to the largest step) are one.
SAME_POINT = 1e-6
#: At most this many branches (starts, and branches switched onto) are followed.
MAX_BRANCHES = 64


def parse_range(text: str, option: str = "--param") -> tuple[str, float, float]:
    """``NAME=START:STOP`` as (name, start, stop)."""
    name, sep, rest = text.partition("=")
    a, colon, b = rest.partition(":")
    try:
        start, stop = float(a), float(b)
    except ValueError:
        start = stop = None
    if not sep or not colon or not name.strip() or start is None or stop is None or \
            not np.isfinite(start) or not np.isfinite(stop) or start == stop:
        raise UsageError(f"{option}: expected NAME=START:STOP with two different finite "
                         f"numbers, got '{text}'")
    return name.strip(), start, stop


class Continuation:
    """One continuation run (see the module docstring)."""

    def __init__(self, spec, parameter: str, start: float, stop: float,
                 max_step: float | None = None, max_points: int = MAX_POINTS):
        self.model = ContinuationModel(spec, parameter)
        self.start, self.stop = float(start), float(stop)
        self.low, self.high = min(start, stop), max(start, stop)
        self.max_step = max_step or abs(stop - start) / STEPS_ACROSS
        self.max_points = max_points
        self.branches: list[tuple[Branch, Tracer, list[PointData]]] = []
        self.specials: list = []
        self.changes: list[list[tuple[np.ndarray, str, str]]] = []
        self.notes: list[str] = []

    def tracer(self) -> Tracer:
        return Tracer(self.model, self.low, self.high, self.max_step,
                      self.max_step * MIN_STEP, self.max_points)

    # --- starts ------------------------------------------------------------------------
    def starts_at(self, value: float) -> list[tuple[np.ndarray, int]]:
        """(y, continuum dimension) of every equilibrium set found at p = value."""
        from cdyn.engine.analysis.equilibria import find_equilibria
        from cdyn.engine.analysis.stability import _sample
        from cdyn.engine.model.system import ConstrainedSystem

        model = self.model
        _, sets, _ = find_equilibria(ConstrainedSystem(model.at_value(value)))
        out = []
        for s in sets:
            if s.kind == "isolated":
                point = s.point()
            else:
                values = {p: sp.Float(_sample(*s.ranges.get(p, (None, None))), 30)
                          for p in s.parameters}
                point = {str(q): float(sp.N(s.parametrization.get(q, q).xreplace(values), 30))
                         for q in model.system.q}
            q = np.array([point[name] for name in model.names], dtype=float)
            if not self._in_bounds(q):
                continue
            y = with_multipliers(model, q, value)
            out.append((y, s.dimension if s.kind != "isolated" else 0))
        return out

    def _in_bounds(self, q: np.ndarray) -> bool:
        """Whether q lies in the spec's ``equilibria.bounds`` box (a symbolic solution such
        as 2 pi - acos(...) may lie outside the box the search was asked about)."""
        bounds = self.model.spec.equilibria.get("bounds", {})
        for name, value in zip(self.model.names, q, strict=True):
            low, high = bounds.get(name, (-np.inf, np.inf))
            if not low - 1e-12 <= value <= high + 1e-12:
                return False
        return True

    def _known(self, y: np.ndarray) -> bool:
        tol = SAME_BRANCH * self.max_step
        return any(t.on_branch(y, b, tol) for b, t, _ in self.branches)

    def _follow(self, y: np.ndarray, direction: float, origin: str, dimension: int = 0,
                tau0: np.ndarray | None = None, via: np.ndarray | None = None) -> None:
        """Correct y at its p, and follow its branch in the direction of p ``direction``
        (or along tau0, from the branch point ``via``, which becomes its first point)."""
        if len(self.branches) >= MAX_BRANCHES:
            if not any("branches followed" in n for n in self.notes):
                self.notes.append(f"stopped after {MAX_BRANCHES} branches followed")
            return
        tracer = self.tracer()
        if dimension:
            tracer.set_pins(y)
        if tau0 is None:
            y = tracer.solve_at(y, y[-1])
            if y is None or self._known(y):
                return
            e = np.zeros(len(y))
            e[-1] = direction
            tau0 = tracer.tangent(y, e)
            if tau0 is None:
                self.notes.append(f"no tangent at the start p = {y[-1]:.10g} (a singular "
                                  "point); not followed")
                return
        elif self._known(y):
            return
        if dimension:
            self.notes.append(f"a {dimension}-dimensional continuum of equilibria at "
                              f"p = {y[-1]:.10g} is followed as a set through one "
                              f"representative point ({self._text(y)})")
        branch = tracer.trace(y, tau0, origin)
        if via is not None:
            branch.ys.insert(0, via)
            branch.taus.insert(0, tau0)
        self._analyse(branch, tracer)

    def _analyse(self, branch: Branch, tracer: Tracer) -> None:
        data = [point_data(tracer, y, tau) for y, tau in zip(branch.ys, branch.taus,
                                                                  strict=True)]
        # The branch-point determinant of a pair uses one bordering row (a's tangent).
        locator = Locator(tracer)
        points: list[PointData] = [data[0]] if data else []
        changes: list[tuple[np.ndarray, str, str]] = []
        switches = []
        for a, b in zip(data, data[1:], strict=False):
            a_rel = replace(a, det=_det(tracer, a.y, a.tau))
            b_rel = replace(b, det=_det(tracer, b.y, a.tau))
            damped = self.model.damped(a.y)
            inserted = []
            for sp_ in locator.events(a_rel, b_rel, damped):
                if self._new_special(sp_):
                    self.specials.append(sp_)
                    inserted.append(point_data(tracer, sp_.y, a.tau))
                    if sp_.kind == "branch_point":
                        switches.append(sp_)
            if a.verdict != b.verdict:
                before = a.verdict
                for y, verdict in locator.verdict_changes(a, b):
                    changes.append((y, before, verdict))
                    inserted.append(point_data(tracer, y, a.tau))
                    before = verdict
            # the located points in their order along the branch
            points.extend(sorted(inserted, key=lambda d: float(
                np.sum(tracer.w * a.tau * (d.y - a.y)))))
            points.append(b)
        self.branches.append((branch, tracer, points))
        self.changes.append(changes)
        for s in switches:
            for y1, tau1 in locator.switch(s):
                self._follow(y1, 0.0, "branch point", tau0=tau1, via=s.y)

    def _new_special(self, s) -> bool:
        tol = SAME_POINT * self.max_step
        for other in self.specials:
            if np.max(np.abs((other.y - s.y)[self._qp()])) <= tol * 10:
                if other.kind == s.kind or {other.kind, s.kind} == {"fold", "branch_point"}:
                    if s.kind == "branch_point" and other.kind == "fold":
                        other.kind = "branch_point"  # a pitchfork seen from its side branch
                    return False
        return True

    def _qp(self) -> np.ndarray:
        n, N = self.model.n, self.model.N
        return np.r_[np.arange(n), N]

    def _text(self, y: np.ndarray) -> str:
        return ", ".join(f"{k}={v:.6g}" for k, v in zip(self.model.names, y, strict=False))

    # --- the run -----------------------------------------------------------------------
    def run(self) -> dict:
        direction = 1.0 if self.stop > self.start else -1.0
        for value, sign, origin in ((self.start, direction, "start"),
                                    (self.stop, -direction, "stop")):
            for y, dim in self.starts_at(value):
                self._follow(y, sign, origin, dim)
        return self.document()

    def document(self) -> dict:
        names = self.model.names
        branches = []
        for (branch, _, points), changes in zip(self.branches, self.changes, strict=True):
            entry = {"points": [self._entry(d) for d in points],
                     "verdict_changes": [{"p": float(y[-1]), "q": self._q(y), "from": a,
                                          "to": b} for y, a, b in changes]}
            if branch.end and branch.end != "range limit":
                self.notes.append(f"branch {len(branches)} ends: {branch.end}")
            branches.append(entry)
        specials = sorted(self.specials, key=lambda s: s.y[-1])
        return {"parameter": self.model.parameter, "coordinates": list(names),
                "branches": branches,
                "special_points": [{"kind": s.kind, "p": float(s.y[-1]), "q": self._q(s.y),
                                    "frequency": s.frequency} for s in specials],
                "notes": self.notes}

    def _q(self, y: np.ndarray) -> dict:
        return {k: float(v) for k, v in zip(self.model.names, y, strict=False)}

    def _entry(self, d: PointData) -> dict:
        roots = sorted(d.roots, key=lambda z: (abs(z), z.imag))
        return {"p": float(d.y[-1]), "q": self._q(d.y),
                "eigenvalues": [[float(z.real), float(z.imag)] for z in roots],
                "verdict": d.verdict}


def continuation_document(spec, parameter: str, start: float, stop: float,
                          max_step: float | None = None) -> dict:
    """The continuation document of ``spec`` over parameter in [start, stop]."""
    return Continuation(spec, parameter, start, stop, max_step).run()


def numeric_verdict(model: ContinuationModel, q: dict[str, float], value: float
                    ) -> tuple[str, np.ndarray]:
    """The numeric path's verdict and the 2n roots of Eq. (125) at the equilibrium q with
    the parameter at ``value`` (the multipliers solved from Q + A^T lam = 0)."""
    from cdyn.engine.analysis.special_points import classify_roots

    y = with_multipliers(model, np.array([q[name] for name in model.names], dtype=float),
                         value)
    roots = model.eigenvalues(y)
    return classify_roots(model, y, roots), roots


def with_multipliers(model: ContinuationModel, q: np.ndarray, value: float) -> np.ndarray:
    """y = (q, lam, p) (N + 1,) with the multipliers of Q + A^T lam = 0 in least squares."""
    y = np.concatenate([q, np.zeros(model.N - model.n), [value]]).astype(float)
    if model.N > model.n:
        J = model.J(y)
        y[model.n:model.N] = np.linalg.lstsq(J[:model.n, model.n:model.N],
                                             -model.F(y)[:model.n], rcond=None)[0]
    return y
