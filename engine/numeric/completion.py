"""Completing initial data: solve the open unknowns with the given values held fixed.

The constraints F(x) = 0 (phi at the positions; [phi_dot; psi] at the velocities) are
solved for the entries the spec leaves open, by damped Newton (:func:`.newton.newton`)
from a fixed sequence of starts, the given entries never moving:

1. the guess: ``initial.guess`` where given, else 0;
2. +L and -L: every open entry at +L_j (then -L_j), where L_j is the length the
   constraints set along that entry: the smallest 2^k (k = -10..20) at which moving the
   entry alone from the guess changes F by as much as F's size at the guess (x^2 + y^2 - 1
   at x = 0.5 gives L_y = 1);
3. only when none of these converged: RANDOM_STARTS starts drawn uniformly in
   [-2 L_j, 2 L_j] around 0 from a generator seeded with RANDOM_SEED (the same on every
   run and machine).

The first start in this order that converges gives the completion taken. The solutions
of the deterministic starts are compared: distinct ones are the branches a user may pick
with ``initial.guess``. When the open unknowns outnumber the independent constraints the
completion is a continuum, not a set of branches; the one nearest the start is taken.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cdyn.engine.numeric.newton import max_abs, newton

#: Random starts tried when the guess and the +-L starts all fail.
RANDOM_STARTS = 8
#: Seed of their generator: a spec completes the same way on every run.
RANDOM_SEED = 20240601
#: The probe lengths 2^k of the +-L starts.
PROBE_EXPONENTS = range(-10, 21)
#: Two solutions are the same branch when they differ by less than this, relative to
#: 1 + their size (Newton converges to ~1e-14).
SAME_BRANCH_RTOL = 1e-8
#: Relative singular-value cut-off of the rank of dF/dx_open at a solution.
RANK_RCOND = 1e-10


@dataclass
class Start:
    """One start of the search: its label (as a user reads it) and its values."""

    label: str
    x: np.ndarray


@dataclass
class Completion:
    """The outcome of :func:`complete`.

    Attributes
    ----------
    x : ndarray
        The completion taken, or (when none was found) the start whose Newton iterate came
        nearest to F = 0 (the point a projection starts from).
    found : bool
    start : Start or None
        The start the completion taken came from.
    branches : list of ndarray
        The distinct solutions of the deterministic starts, the one taken first.
    continuum : bool
        More open unknowns than independent constraints at the solution.
    failures : list of (str, str)
        (start label, why Newton stopped) of the starts that did not converge, in order.
    n_starts : int
    """

    x: np.ndarray
    found: bool
    start: Start | None = None
    branches: list[np.ndarray] = field(default_factory=list)
    continuum: bool = False
    failures: list[tuple[str, str]] = field(default_factory=list)
    n_starts: int = 0


def probe_lengths(residual: Callable, x0: np.ndarray, free: np.ndarray) -> np.ndarray:
    """L_j (len(x0),) of the module docstring for each open entry (1 where F does not
    respond to it, and at the given entries)."""
    F0, _ = residual(x0)
    size = max(max_abs(F0), np.finfo(float).tiny)
    lengths = np.ones(len(x0))
    for j in np.flatnonzero(free):
        for k in PROBE_EXPONENTS:
            step = 2.0 ** k
            changes = []
            for sign in (1.0, -1.0):
                trial = x0.copy()
                trial[j] += sign * step
                F, _ = residual(trial)
                changes.append(max_abs(F - F0) if np.all(np.isfinite(F)) else np.inf)
            if max(changes) >= size:
                lengths[j] = step
                break
    return lengths


def deterministic_starts(x0: np.ndarray, free: np.ndarray, lengths: np.ndarray,
                         guess_label: str) -> list[Start]:
    """The guess, then +L and -L on the open entries (the given ones kept)."""
    starts = [Start(guess_label, x0.copy())]
    for sign, name in ((1.0, "+L"), (-1.0, "-L")):
        x = x0.copy()
        x[free] = sign * lengths[free]
        starts.append(Start(f"{name} = {_values(sign * lengths[free])}", x))
    return starts


def random_starts(x0: np.ndarray, free: np.ndarray, lengths: np.ndarray) -> list[Start]:
    """RANDOM_STARTS seeded starts uniform in [-2 L_j, 2 L_j] on the open entries."""
    rng = np.random.default_rng(RANDOM_SEED)
    starts = []
    for i in range(RANDOM_STARTS):
        x = x0.copy()
        x[free] = rng.uniform(-2.0, 2.0, size=int(free.sum())) * lengths[free]
        starts.append(Start(f"random start {i + 1} of {RANDOM_STARTS} = "
                            f"{_values(x[free])}", x))
    return starts


def complete(residual: Callable, x0: np.ndarray, free: np.ndarray, guess_label: str
             ) -> Completion:
    """Solve residual(x) = 0 over the entries where ``free`` is True (see the module
    docstring); ``x0`` holds the given values and the guess."""
    lengths = probe_lengths(residual, x0, free)
    result = Completion(x0.copy(), False)
    best = np.inf
    for phase in ("deterministic", "random"):
        if phase == "random":
            if result.found:
                break
            starts = random_starts(x0, free, lengths)
        else:
            starts = deterministic_starts(x0, free, lengths, guess_label)
        for start in starts:
            result.n_starts += 1
            x, ok, why = newton(residual, start.x, free)
            if not ok:
                result.failures.append((start.label, why))
                F, _ = residual(x)
                size = max_abs(F) if np.all(np.isfinite(F)) else np.inf
                if not result.found and size < best:
                    best, result.x = size, x
                continue
            if not result.found:
                result.found, result.x, result.start = True, x, start
                result.continuum = _is_continuum(residual, x, free)
            if phase == "deterministic" and not any(_same(x, b) for b in result.branches):
                result.branches.append(x)
            if phase == "random":
                break
    if result.continuum:
        result.branches = result.branches[:1]
    return result


def _is_continuum(residual: Callable, x: np.ndarray, free: np.ndarray) -> bool:
    _, J = residual(x)
    Jf = J[:, free]
    if not Jf.size:
        return bool(free.sum())
    s = np.linalg.svd(Jf, compute_uv=False)
    rank = int((s > RANK_RCOND * max(s.max(initial=0.0), 1e-300)).sum())
    return rank < int(free.sum())


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return max_abs(a - b) <= SAME_BRANCH_RTOL * (1.0 + max(max_abs(a), max_abs(b)))


def _values(v: np.ndarray) -> str:
    return ", ".join(f"{x:.6g}" for x in v)
