"""Consistent initial data: complete, project or check against phi = 0, phi_dot = 0, psi = 0.

Positions first (phi(q, t0) = 0), then velocities ([phi_dot; psi](q0, q_dot, t0) = 0; psi
may be nonlinear in q_dot). Each stage:

1. completes the values the spec leaves open with the given values held fixed, from the
   guess (``initial.guess``, else 0) and further starts (:mod:`.completion`); when several
   branches exist, the notes say which one was taken and how ``initial.guess`` picks
   another;
2. only when no completion exists with the given values fixed, and ``consistency:
   project`` (the default): moves *all* values to the nearest consistent state in the
   M-weighted norm; every given value that moved is an :class:`InitialWarning` with the
   size of the move;
3. with ``consistency: check`` no given value is ever changed: residuals beyond
   ``tolerance`` are refused.

The mass matrix is then tested at the positions (:mod:`.mass_check`, the same test a run
applies at every evaluation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine.errors import Problem, SpecError
from cdyn.engine.numeric.completion import Completion, complete
from cdyn.engine.numeric.mass_check import mass_singularity
from cdyn.engine.numeric.newton import converged, max_abs, project

if TYPE_CHECKING:  # sympy-free at run time (a warm run, engine/warm.py, has no sympy)
    from cdyn.engine.numeric.interface import NumericModel

__all__ = ["InitialState", "InitialWarning", "consistent_initial_state", "constraint_labels",
           "project"]

#: Kind of the warning of a given value that a projection moved.
MOVED_GIVEN_VALUE = "moved_given_value"


@dataclass(frozen=True)
class InitialWarning:
    """A given initial value that cdyn changed: what, by how much and why.

    Attributes
    ----------
    kind : str
        MOVED_GIVEN_VALUE.
    field : str
        The spec field, e.g. ``initial.q.x``.
    name : str
        The coordinate or velocity (``x``, ``x_dot``).
    given, used : float
        The value given and the value the run starts from.
    message : str
        One sentence for the summary's warning line.
    """

    kind: str
    field: str
    name: str
    given: float
    used: float
    message: str

    @property
    def size(self) -> float:
        """|used - given|: the size of the move."""
        return abs(self.used - self.given)

    def as_dict(self) -> dict:
        """The warning as the summary, the JSON output and the result file carry it."""
        return {**asdict(self), "size": self.size}

    @classmethod
    def from_dict(cls, doc: dict) -> InitialWarning:
        return cls(doc["kind"], doc["field"], doc["name"], float(doc["given"]),
                   float(doc["used"]), doc["message"])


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
        Names solved from the constraints (``x1``, ``x1_dot``) with their start.
    moved : list of (str, float, float)
        Given values changed by projection: (name, given, used).
    residuals : dict of str to float
        |constraint| at the state used, by constraint field name.
    notes : list of str
        Human-readable account of what was done (branches, starts tried).
    warnings : list of InitialWarning
        Every given value that was changed (the same moves as ``moved``, structured).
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
    warnings: list[InitialWarning] = field(default_factory=list)

    @property
    def position_correction(self) -> float:
        d = self.q0 - self.q_given
        return float(np.linalg.norm(np.where(np.isnan(d), 0.0, d)))

    @property
    def velocity_correction(self) -> float:
        d = self.q_dot0 - self.q_dot_given
        return float(np.linalg.norm(np.where(np.isnan(d), 0.0, d)))


def constraint_labels(h: int, u: int, names: tuple | None = None
                      ) -> tuple[list[str], list[str]]:
    """Field names of the h position-level rows and the h + u velocity-level rows.

    Parameters
    ----------
    h, u : int
    names : (sequence of str, sequence of str), optional
        The spec's names of the holonomic and nonholonomic rows
        (:meth:`~cdyn.engine.spec.document.Spec.constraint_names`: an expanded family
        entry is ``constraints.holonomic[i=3]``); default the positional
        ``constraints.holonomic[k]``.
    """
    if names is None:
        names = ([f"constraints.holonomic[{i}]" for i in range(h)],
                 [f"constraints.nonholonomic[{i}]" for i in range(u)])
    h_labels = list(names[0])
    v_labels = [f"d/dt {name}" for name in h_labels] + list(names[1])
    return h_labels, v_labels


def consistent_initial_state(model: NumericModel, p: np.ndarray | None = None
                             ) -> InitialState:
    """Complete, project or check the spec's initial data (see module docstring).

    Parameters
    ----------
    model : NumericModel
        A model with its ``system.spec`` (a lambdified model, or a library model over one).
    p : ndarray (k,), optional
        Parameter values (default the model's).

    Raises
    ------
    SpecError
        When the data cannot be made consistent (naming the constraint), when
        ``consistency: check`` finds residuals above ``tolerance`` or no completion with
        the given values fixed, or when M is not usable at the initial positions.
    """
    spec = model.system.spec
    init = spec.initial
    p = model.p if p is None else p
    t0 = spec.simulate.t_start
    names = list(spec.coordinates)
    vnames = [c + "_dot" for c in names]

    # A large family's values (spec/family_lazy_values.py) give all their floats at once,
    # sympy's float of each exact value without making most of them.
    q_given = np.array(init.q.floats(names) if hasattr(init.q, "floats") else
                       [float(init.q[c]) if c in init.q else np.nan for c in names])
    v_given = np.array(init.q_dot.floats(vnames) if hasattr(init.q_dot, "floats") else
                       [float(init.q_dot[v]) if v in init.q_dot else np.nan for v in vnames])
    guess = {k: float(v) for k, v in init.guess.items()}
    q = np.where(np.isnan(q_given), [guess.get(c, 0.0) for c in names], q_given)
    qd = np.where(np.isnan(v_given), [guess.get(v, 0.0) for v in vnames], v_given)
    state = InitialState(t0, q, qd, q_given, v_given)
    h_labels, v_labels = constraint_labels(model.h, model.u, spec.constraint_names())

    # Positions.
    free = np.isnan(q_given)
    if model.h:
        q = _Stage(spec, state, names, h_labels, "q").solve(
            lambda x: model.phi(t0, x, p), q, free, lambda: None)
    elif free.any():
        state.notes.append("unconstrained coordinates not given start at their guess or 0: "
                           + ", ".join(c for c, f in zip(names, free, strict=True) if f))
        state.solved.extend(f"{c} = {q[i]:.17g} (not given; unconstrained)"
                            for i, c in enumerate(names) if free[i])
    # M is made only where it is used: checked where the spec's M is not the identity (the
    # n x n Cholesky of M = I took 14 s at n = 6000), and the velocity projection's metric,
    # made only when the velocities are projected (a consistent start of the chain of 3000
    # links needs no M: the dense n x n array is 288 MB, ~0.5 s to make).
    M = None
    if not model.is_identity_mass:
        M = model.mass_matrix(t0, q, p)
        _check_mass(M, spec, t0, q, names)

    def metric() -> np.ndarray:
        return M if M is not None else np.eye(model.n)  # exactly the identity M

    # Velocities (phi_dot and psi at the positions just found).
    free_v = np.isnan(v_given)
    if model.m:
        qd = _Stage(spec, state, vnames, v_labels, "q_dot").solve(
            lambda v: model.velocity_residual(t0, q, v, p), qd, free_v, metric)
    elif free_v.any():
        state.notes.append("velocities not given start at their guess or 0: "
                           + ", ".join(v for v, f in zip(vnames, free_v, strict=True) if f))
    state.q0, state.q_dot0 = q, qd
    phi, _ = model.phi(t0, q, p)
    g, _ = model.velocity_residual(t0, q, qd, p)
    state.residuals = {lab: float(abs(r)) for lab, r in zip(h_labels, phi, strict=True)}
    state.residuals.update({lab: float(abs(r)) for lab, r in zip(v_labels, g, strict=True)})
    if init.consistency == "check":
        bad = {k: r for k, r in state.residuals.items() if r > init.tolerance}
        if bad:
            problems = [Problem("initial", f"violates {k}: residual {r:.3e} > tolerance "
                                f"{init.tolerance:g} (consistency: check)",
                                spec.lines.get("initial")) for k, r in bad.items()]
            raise SpecError(spec.source, problems)
    return state


class _Stage:
    """One stage (positions or velocities) of :func:`consistent_initial_state`."""

    def __init__(self, spec, state: InitialState, names: list[str], labels: list[str],
                 kind: str):
        self.spec, self.state, self.names, self.labels, self.kind = \
            spec, state, names, labels, kind
        self.what = "positions" if kind == "q" else "velocities"
        self.guessed = set(spec.initial.guess)
        self.guess_label = ""

    def solve(self, residual, x0: np.ndarray, free: np.ndarray,
              metric: Callable[[], np.ndarray | None]) -> np.ndarray:
        """The state of this stage: completed, or else projected (or refused).

        ``metric()`` gives the projection's positive definite weight (n, n), None for the
        identity; called only when the stage projects."""
        init = self.spec.initial
        if free.any():
            self.guess_label = self._guess_label(x0, free)
            found = complete(residual, x0, free, self.guess_label)
            if found.found:
                self._report(found, x0, free)
                return found.x
            x, why = found.x, self._why_not(found)
        else:
            x = x0.copy()
            if converged(residual(x)[0], x):
                return x
            why = "the given values do not satisfy the constraints"
        if init.consistency == "check":
            if free.any() and max_abs(residual(x)[0]) > init.tolerance:
                self._fail(residual, x, f"no completion with the given values held fixed: "
                           f"{why}; consistency: check moves no given value", projected=False)
            return x  # the caller reports the residuals against `tolerance`
        return self._project(residual, x, free, metric, why)

    def _guess_label(self, x0: np.ndarray, free: np.ndarray) -> str:
        parts = [f"{self.names[i]} = {x0[i]:g}" for i in np.flatnonzero(free)]
        given = any(self.names[i] in self.guessed for i in np.flatnonzero(free))
        return ("initial.guess " if given else "the default guess ") + ", ".join(parts)

    def _report(self, found: Completion, x0: np.ndarray, free: np.ndarray) -> None:
        """The solved lines and, when several branches exist, which one was taken."""
        state, idx = self.state, np.flatnonzero(free)
        from_guess = found.start.label == self.guess_label
        for i in idx:
            origin = f"from guess {x0[i]:g}" if from_guess else \
                f"from {found.start.label} after the guess {x0[i]:g} failed"
            state.solved.append(f"{self.names[i]} = {found.x[i]:.17g} ({origin})")
        if not from_guess:
            why = found.failures[0][1] if found.failures else "no convergence"
            state.notes.append(
                f"{self.what}: Newton did not converge from {self.guess_label} ({why}); "
                f"completed from the start {found.start.label} instead (the starts: the "
                "guess, then +-L with L read from the constraints, then seeded random ones)")
        open_names = [self.names[i] for i in idx]
        if found.continuum:
            state.notes.append(
                f"{self.what}: the constraints do not determine {', '.join(open_names)} "
                "alone (a continuum of completions); the one nearest the start was taken: "
                "give more values under initial to pick another")
        elif len(found.branches) > 1:
            others = "; ".join(_assignment(open_names, b[idx]) for b in found.branches[1:])
            pick = ", ".join(f"{n}: {v:.6g}" for n, v in zip(open_names, found.branches[1][idx],
                                                              strict=True))
            state.notes.append(
                f"{self.what}: {len(found.branches)} completions with the given values "
                f"fixed; taken {_assignment(open_names, found.x[idx])}, other(s): {others}; "
                f"set initial.guess: {{{pick}}} to take another")

    def _why_not(self, found: Completion) -> str:
        reasons = sorted({why for _, why in found.failures})
        return (f"{found.n_starts} starts tried (the guess, +-L, {found.n_starts - 3} "
                f"seeded random), none converged ({'; '.join(reasons)})")

    def _project(self, residual, x: np.ndarray, free: np.ndarray, metric, why: str
                 ) -> np.ndarray:
        """Move all values to the nearest consistent state; every given value that moved is
        a warning with the size of the move."""
        spec, state = self.spec, self.state
        before = x.copy()
        x, ok = project(residual, x, metric())
        if not ok and max_abs(residual(x)[0]) > spec.initial.tolerance:
            self._fail(residual, x, "no consistent state nearby (singular constraint "
                       "Jacobian or no real solution)", projected=True)
        moved = [(self.names[i], float(before[i]), float(x[i])) for i in range(len(x))
                 if not free[i] and x[i] != before[i]]
        for name, a, b in moved:
            field_name = f"initial.{self.kind}.{name}"
            state.warnings.append(InitialWarning(
                MOVED_GIVEN_VALUE, field_name, name, a, b,
                f"{field_name}: the given value {a:.10g} was moved to {b:.10g} (by "
                f"{abs(b - a):.3e}): {why}; consistency: project moved it to the nearest "
                "consistent state (consistency: check refuses instead)"))
        for i in np.flatnonzero(free):
            state.solved.append(f"{self.names[i]} = {x[i]:.17g} (projected with the given "
                                "values)")
        state.moved.extend(moved)
        if moved:
            state.notes.append("projected onto the constraints (M-weighted nearest state): "
                               + ", ".join(f"{n} {a:.6g} -> {b:.6g}" for n, a, b in moved))
        return x

    def _fail(self, residual, x, why: str, projected: bool):
        F, _ = residual(x)
        F = np.where(np.isfinite(F), F, np.inf)
        worst = int(np.argmax(np.abs(F)))
        action = "projected onto" if projected else "solved from"
        spec = self.spec
        raise SpecError(spec.source, [Problem(
            "initial", f"{self.what} cannot be {action} {self.labels[worst]} (residual "
            f"{abs(F[worst]):.3e}): {why}; give other values or a `guess`",
            spec.lines.get("initial"))])


def _assignment(names: list[str], values: np.ndarray) -> str:
    return ", ".join(f"{n} = {v:.10g}" for n, v in zip(names, values, strict=True))


def _check_mass(M, spec, t0, q, names):
    """Refuse a mass matrix that fails :func:`~.mass_check.mass_singularity` at the start
    (the test every evaluation of a run applies); a kinetic energy's M = d2T/dq_dot2 is
    reported at the field the user wrote."""
    found = mass_singularity(M, names)
    if found is not None:
        where = ", ".join(f"{c}={v:.6g}" for c, v in zip(names, q, strict=True))
        kinetic = getattr(spec, "kinetic_energy", None) is not None
        field_name = "kinetic_energy" if kinetic else "mass"
        what = "kinetic energy (its M = d2T/dq_dot dq_dot)" if kinetic else "mass matrix"
        raise SpecError(spec.source, [Problem(
            field_name, f"{what} " + found.reason(f" at the initial state t={t0:g}, {where}"),
            spec.lines.get(field_name))])
