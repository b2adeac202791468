"""Checks of a finished run: the rank audit and failure diagnosis of a compiled run (by
replays on the Python driver, which watches the rank of A), the stiffness check of an
explicit run and the tolerance note."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cdyn.engine.contract.methods import DEFAULT_METHOD, STIFF_METHOD, stability_radii
from cdyn.engine.formulations import Formulation
from cdyn.engine.integrate.diagnosis import state_diagnosis
from cdyn.engine.integrate.driver import integrate_python
from cdyn.engine.integrate.methods import METHODS, fd_jacobian
from cdyn.engine.integrate.trajectory import DIAGNOSED_CAUSES, CauseKind, Trajectory
from cdyn.engine.numeric.dynamics import RANK_LOSS_RCOND, DynamicsError

#: Wall-time budget (s) of the Python replay that diagnoses a failed compiled run.
REPLAY_WALL_TIME = 20.0
#: The replays' step budget (the wall time bounds them first).
REPLAY_MAX_STEPS = 10**7
#: A successful compiled run is audited for a velocity jump between samples: an interval
#: whose velocity change exceeds IMPULSE_FACTOR times that of the intervals two away (and
#: IMPULSE_FLOOR relative to the speeds) is replayed in Python, which watches the rank of
#: A at every step; at most AUDIT_MAX_REPLAYS intervals, the largest jumps first.
IMPULSE_FACTOR = 20.0
IMPULSE_FLOOR = 1e-6
AUDIT_MAX_REPLAYS = 8
#: A suspect interval is not replayed when A is far from a rank loss at both of its ends
#: compared with how much A changes across it: sigma_r0(B) / scale above this multiple of
#: |B(end) - B(start)|_2 / scale (Weyl: sigma_r0 moves by at most the change of B) plus
#: RANK_LOSS_RCOND. A stiff transient (strong damping's initial layer, A constant) is a
#: fast velocity change, not a step across a rank loss; a branch switch at tangent
#: constraints starts or ends near sigma_r0 = 0, a margin of the order of the change.
AUDIT_FAR_FACTOR = 10.0
#: The rank audit needs this many samples (its reference intervals lie two away).
AUDIT_MIN_SAMPLES = 6
#: Length of the stability interval on the negative real axis, |h lambda| (Hairer-Wanner;
#: each explicit method's record, contract.methods): a step size pinned near it means the
#: step is limited by stability, not accuracy.
STABILITY_BOUNDARY = stability_radii()
#: An explicit run is flagged stiff-bound when the median h*rho(J)/boundary exceeds this.
STIFF_BOUND_FRACTION = 0.35
#: The stiffness check needs this many accepted steps.
STIFFNESS_MIN_STEPS = 20
#: Above this first-order size the stiffness diagnostic samples 3 steps instead of 12.
STIFFNESS_FEW_SAMPLES_ABOVE = 64
#: Up to this first-order size rho(J) is the largest |eigenvalue| of the dense
#: finite-difference Jacobian (single-threaded BLAS: 12 ms at 200 x 200, 55 ms at 400).
STIFFNESS_DENSE_MAX = 400
#: Above this first-order size the stiffness diagnostic never forms the Jacobian (its
#: n^2 entries by n + 1 evaluations): the spectral radius comes from Jacobian-vector
#: products by finite differences, one evaluation each (ARPACK needs tens), so the check
#: costs O(n) evaluations per sample. It was 2000, with ARPACK on the dense Jacobian
#: between: 0.3-1.4 s of CPU at 2n = 1200 (the chain of 300 links, most of its warm run)
#: and 1.4-2.0 s at 2000 against 0.07-0.15 s matrix-free, with an indicator that agrees
#: to about 1 % (ARPACK's tolerance and the differences' error) and that had no stable
#: last digits before (ARPACK's random start).
STIFFNESS_MATRIX_FREE_ABOVE = STIFFNESS_DENSE_MAX
#: Relative accuracy ARPACK is asked for (the indicator is compared with a fraction).
STIFFNESS_EIGS_TOL = 1e-3
#: Eigenvalues of largest magnitude ARPACK finds (the largest of them is rho), and the
#: seed of its fixed starting vector.
STIFFNESS_EIGS_K = 6
STIFFNESS_EIGS_SEED = 0
#: A note says that atol, not rtol, sets a component's accuracy when atol / max|y_i|
#: exceeds this multiple of rtol (and TOLERANCE_NOTE_FLOOR): e.g. the car axis problem in
#: units where lengths are 1e-8 with atol = 1e-12 runs "ok" but only to 1e-4 relative.
TOLERANCE_NOTE_FACTOR = 1e3
TOLERANCE_NOTE_FLOOR = 1e-6


@dataclass(frozen=True)
class RankAudit:
    """What :func:`audit_rank` did with one compiled run (the result's ``rank_audit``).

    Attributes
    ----------
    applied : bool
        Whether the samples were examined.
    skipped : str
        Why not ('' when applied).
    suspects : int
        Intervals between samples with a velocity jump (IMPULSE_FACTOR).
    replayed : tuple of (float, float)
        The intervals replayed in Python (at most AUDIT_MAX_REPLAYS), in time order.
    rank_loss_at : float or None
        Start of the interval where a replay found a rank loss (the run was cut there).
    """

    applied: bool
    skipped: str = ""
    suspects: int = 0
    replayed: tuple[tuple[float, float], ...] = ()
    rank_loss_at: float | None = None

    def followed_by(self, later: RankAudit) -> RankAudit:
        """This audit and that of a later segment of the same run (checkpoints)."""
        applied = self.applied or later.applied
        return RankAudit(applied, "" if applied else later.skipped,
                         self.suspects + later.suspects, self.replayed + later.replayed,
                         self.rank_loss_at if self.rank_loss_at is not None
                         else later.rank_loss_at)

    def to_dict(self) -> dict:
        """The JSON-able form (the result file's ``solver/rank_audit``)."""
        return {"applied": self.applied, "skipped": self.skipped, "suspects": self.suspects,
                "replayed": [list(x) for x in self.replayed],
                "rank_loss_at": self.rank_loss_at}


def diagnose_failure(formulation: Formulation, traj: Trajectory, *, rtol: float,
                     atol: float, method: str = DEFAULT_METHOD,
                     max_wall_time: float = REPLAY_WALL_TIME) -> None:
    """Say why a failed compiled run failed, when a diagnosis names a cause.

    The C driver stops with the solver's own message ("step size too small"); the Python
    driver also watches the rank of A at every accepted state. The state where the C
    driver stopped is examined first; else the last stretch, from the last sample to the
    failure time, is replayed in Python (the run's method, the same tolerances, at most
    REPLAY_WALL_TIME). A cause in DIAGNOSED_CAUSES is added to the message."""
    if traj.status != "failed" or traj.cause is not None:  # the driver knows why
        return
    if traj.last_state is not None:  # the C driver's state where it stopped
        found = state_diagnosis(formulation, traj.t_last, *traj.last_state)
        if found:
            traj.add_diagnosis(found, f"diagnosis at the last state: {found.message}")
            return
    if not isinstance(traj.t, list) or not traj.t:
        return
    t_from, t_to = traj.t[-1], traj.t_last
    if not (math.isfinite(t_to) and t_to > t_from):
        return
    replay = _replay(formulation, method, t_from, traj.q[-1], traj.q_dot[-1], t_to, rtol,
                     atol, min(max_wall_time, REPLAY_WALL_TIME))
    if replay.cause is not None and replay.cause.kind in DIAGNOSED_CAUSES:
        traj.add_diagnosis(replay.cause, f"diagnosis (Python replay from t={t_from:.17g}): "
                                         f"{replay.message}")


def audit_rank(formulation: Formulation, traj: Trajectory, *, rtol: float, atol: float,
               method: str = DEFAULT_METHOD) -> RankAudit:
    """Check a compiled run that reported "ok" (or was interrupted) for a rank loss it
    stepped across.

    The C drivers do not watch the rank of A. An integrator that steps across a rank loss
    (tangent constraints) lands on another branch with a velocity jump -- an impulse no
    finite constraint force gives -- and reports success. The jump shows in the stored
    velocities (no model evaluation: a vectorized test of the samples), and the
    suspicious intervals are replayed in Python unless A is far from a rank loss all
    across them (:func:`_far_from_rank_loss`: a stiff transient such as strong damping's
    initial layer is no reason to replay); a rank loss found there turns the run into a
    failure at that time, with the samples after it removed.

    A dependent set (calibration "redundant") is not audited: the C drivers solve it at
    the calibrated rank and test its rank margin at every accepted state, as the Python
    driver does (csrc/uk_rank.c)."""
    cal = formulation.dynamics.calibration
    why = _audit_skipped(traj, cal)
    if why:
        return RankAudit(False, why)
    t = np.asarray(traj.t)
    q, q_dot = np.asarray(traj.q), np.asarray(traj.q_dot)
    dv = np.abs(np.diff(q_dot, axis=0)).max(axis=1)  # (N-1,)
    # The intervals two away on each side: a jump at a sample time splits over the two
    # intervals next to it, which must not serve as each other's reference.
    padded = np.r_[dv[2:4][::-1], dv, dv[-4:-2][::-1]]
    neighbours = np.maximum(padded[:-4], padded[4:])
    floor = IMPULSE_FLOOR * max(np.abs(q_dot).max(), 1.0) + 100 * atol
    ratio = dv / np.maximum(neighbours, floor)
    suspects = np.flatnonzero((ratio > IMPULSE_FACTOR) & (dv > floor))
    n_suspects = len(suspects)
    suspects = suspects[np.argsort(-ratio[suspects])][:AUDIT_MAX_REPLAYS]
    replayed = []
    for k in sorted(suspects.tolist()):
        if _far_from_rank_loss(formulation.dynamics, t[k:k + 2], q[k:k + 2], q_dot[k:k + 2]):
            continue
        replayed.append((float(t[k]), float(t[k + 1])))
        replay = _replay(formulation, method, t[k], q[k], q_dot[k], t[k + 1], rtol, atol)
        if replay.cause is not None and replay.cause.kind is CauseKind.RANK_LOSS:
            traj.t, traj.q, traj.q_dot = traj.t[:k + 1], traj.q[:k + 1], traj.q_dot[:k + 1]
            if len(traj.work):  # the energy balance's W is cut with the samples it belongs to
                traj.work = traj.work[:k + 1]
            text = (f"the compiled run stepped across a rank loss of A between "
                    f"t={t[k]:.17g} and t={t[k + 1]:.17g} (a velocity jump; its samples "
                    f"after it are dropped); Python replay: {replay.message}")
            if traj.status == "interrupted":  # keep the interruption, drop the garbage
                traj.add_diagnosis(replay.cause, text)
            else:
                traj.fail(text, replay.cause)
                traj.t_last = float(t[k])
            return RankAudit(True, "", n_suspects, tuple(replayed), float(t[k]))
    return RankAudit(True, "", n_suspects, tuple(replayed))


def _audit_skipped(traj: Trajectory, cal) -> str:
    """Why :func:`audit_rank` does not apply ('' when it does)."""
    if traj.status not in ("ok", "interrupted"):
        return f"status {traj.status}"
    if cal is None or cal.kind in ("none", "singular"):
        return "no rank calibration to keep"
    if cal.kind == "redundant":
        return "the C driver tested the rank margin at every accepted state (dependent set)"
    if not isinstance(traj.t, list):
        return "samples not held in memory"
    if len(traj.t) < AUDIT_MIN_SAMPLES:
        return f"fewer than {AUDIT_MIN_SAMPLES} samples"
    return ""


def _far_from_rank_loss(dynamics, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray) -> bool:
    """Whether A keeps its rank r0 across a sample interval for certain enough to skip
    its replay: sigma_r0(B) at both ends (B = A L^-T, relative to the calibrated scale)
    exceeds AUDIT_FAR_FACTOR times the change of B between them plus RANK_LOSS_RCOND.

    Parameters
    ----------
    t : ndarray, shape (2,)
    q, q_dot : ndarray, shape (2, n)
        The interval's end samples."""
    cal = dynamics.calibration
    if cal.rank == 0:  # nothing to lose; a rank that rises is the replay's to find
        return False
    try:
        B = []
        for i in range(2):
            M, _, A, _ = dynamics.terms(float(t[i]), q[i], q_dot[i])
            L = dynamics.factor_mass(M, float(t[i]), q[i])
            B.append(A if L is None else np.linalg.solve(L, A.T).T)
    except DynamicsError:
        return False
    if not (np.all(np.isfinite(B[0])) and np.all(np.isfinite(B[1]))):
        return False
    s = [np.linalg.svd(b, compute_uv=False) for b in B]
    scale = max(s[0][0], s[1][0], cal.scale)
    margin = min(s[0][cal.rank - 1], s[1][cal.rank - 1]) / scale
    change = np.linalg.norm(B[1] - B[0], 2) / scale
    return bool(margin > AUDIT_FAR_FACTOR * change + RANK_LOSS_RCOND)


def _replay(formulation, method, t_from, q, q_dot, t_to, rtol, atol,
            max_wall_time: float = REPLAY_WALL_TIME) -> Trajectory:
    """The Python driver (which watches the rank) over [t_from, t_to], with the run's
    method (stiff runs stay cheap) where scipy has it, else DEFAULT_METHOD."""
    y = formulation.initial(t_from, np.asarray(q), np.asarray(q_dot))
    method = method if method in METHODS else DEFAULT_METHOD
    return integrate_python(formulation, method, t_from, y, t_to, np.zeros(0), rtol=rtol,
                            atol=atol, max_steps=REPLAY_MAX_STEPS,
                            max_wall_time=max_wall_time)


def tolerance_note(names: list[str], values: np.ndarray, rtol: float, atol: float) -> str:
    """A note naming the components whose relative accuracy atol limits ('' if none).

    Parameters
    ----------
    names : list of str, length k
    values : ndarray, shape (N, k)
        The stored samples of those components (or their column maxima, (1, k)).
    """
    if not len(values):
        return ""
    scale = np.nanmax(np.abs(values), axis=0)
    limit = max(TOLERANCE_NOTE_FACTOR * rtol, TOLERANCE_NOTE_FLOOR)
    # Components no larger than ~atol are zero up to noise (x_dot = 0 of Example 6D):
    # there is no relative accuracy to speak of, so they are not named.
    bad = [(name, float(atol / s)) for name, s in zip(names, scale, strict=True)
           if np.isfinite(s) and s > 10 * atol and atol / s > limit]
    if not bad:
        return ""
    worst = max(bad, key=lambda x: x[1])
    listed = ", ".join(name for name, _ in bad[:6]) + (", ..." if len(bad) > 6 else "")
    return (f"atol = {atol:g} is large against the size of {listed} (max |{worst[0]}| = "
            f"{atol / worst[1]:.3g}): their error is controlled by atol alone, to about "
            f"{worst[1]:.1g} relative, not rtol = {rtol:g}; scale atol to the values "
            "(e.g. rtol x their size)")


def stiffness_check(formulation: Formulation, method: str, traj: Trajectory,
                    samples: int = 12, rhs: Callable | None = None,
                    fd_jacobian_of_rhs: Callable | None = None
                    ) -> tuple[float | None, bool, str]:
    """Is an explicit run stiff-bound (its step size limited by stability, not accuracy)?

    At up to ``samples`` accepted steps spread over the run, the spectral radius rho of the
    first-order Jacobian (analytic when available, else finite differences; always finite
    differences of ``rhs`` when it is given, e.g. the compiled backend's) is multiplied
    by the step size and compared with the method's stability boundary.
    ``fd_jacobian_of_rhs(t, y)``, when given, is that finite-difference Jacobian of
    ``rhs`` computed in one call (the compiled backend's: 2n + 1 evaluations in C instead
    of as many calls through ctypes; 3 x 200 of them were 12 ms of a 0.26 s chain run).

    Returns
    -------
    (indicator, stiff_bound, note)
        indicator = median of h * rho / boundary (None when not applicable).
    """
    boundary = STABILITY_BOUNDARY.get(method)
    if boundary is None or len(traj.steps) < STIFFNESS_MIN_STEPS or not traj.t:
        return None, False, ""
    times = np.asarray(traj.t)
    if 2 * len(traj.q[0]) > STIFFNESS_FEW_SAMPLES_ABOVE:
        samples = min(samples, 3)
    picks = np.linspace(len(traj.steps) // 10, len(traj.steps) - 1, samples).astype(int)
    ratios = []
    for k in picks:
        t_k, h_k = traj.steps[k]
        i = int(np.clip(np.searchsorted(times, t_k), 0, len(times) - 1))
        y = formulation.initial(times[i], traj.q[i], traj.q_dot[i]) \
            if formulation.full_state else None
        if y is None:
            return None, False, ""
        if len(y) > STIFFNESS_MATRIX_FREE_ABOVE:  # n^2 memory and n evaluations: not
            try:                                 # the Jacobian, its products with vectors
                rho = spectral_radius_matrix_free(rhs or formulation.rhs, times[i], y)
            except DynamicsError:
                continue
            if math.isfinite(rho):
                ratios.append(h_k * rho / boundary)
            continue
        J = formulation.jacobian(times[i], y) if rhs is None and formulation.has_jacobian \
            else None
        if J is None and fd_jacobian_of_rhs is not None:
            try:
                J = fd_jacobian_of_rhs(times[i], y)
            except DynamicsError:
                continue
        if J is None:
            J = fd_jacobian(rhs or formulation.rhs, times[i], y)
        if not np.all(np.isfinite(J)):
            continue
        ratios.append(h_k * _spectral_radius(J) / boundary)
    if not ratios:
        return None, False, ""
    indicator = _median(ratios)
    if indicator > STIFF_BOUND_FRACTION:
        return indicator, True, (
            f"{method} looks stiff-bound: its steps sit at {indicator:.2f} of the stability "
            f"boundary (median h*rho(J)/{boundary:g}); the step size is limited by stability, "
            f"not accuracy. Use method: {STIFF_METHOD} (or auto).")
    return indicator, False, ""


def _median(values: list[float]) -> float:
    """np.median's value for a short list (np.median imports numpy.ma: 17 ms a process)."""
    s = sorted(values)
    k = len(s) // 2
    return float(s[k]) if len(s) % 2 else float((s[k - 1] + s[k]) / 2)


def _spectral_radius(J: np.ndarray) -> float:
    """max |eigenvalue| of a dense J (n, n), n <= STIFFNESS_DENSE_MAX."""
    return float(np.max(np.abs(np.linalg.eigvals(J)), initial=0.0))


def spectral_radius_matrix_free(f: Callable, t: float, y: np.ndarray) -> float:
    """max |lambda| of the Jacobian of ``f(t, y)`` (y: (n,)) at ``y``, from products
    J v ~ (f(t, y + eps v) - f(t, y)) / eps (one evaluation each, eps scaled to y and v as
    the finite-difference Jacobian's columns are); nan when ARPACK does not converge."""
    from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs

    y = np.asarray(y, dtype=float)
    f0 = np.asarray(f(t, y), dtype=float)
    root_eps = math.sqrt(np.finfo(float).eps)
    scale = max(1.0, float(np.linalg.norm(y)))

    def product(v):
        v = np.asarray(v, dtype=float).ravel()
        size = float(np.linalg.norm(v))
        if size == 0.0:
            return np.zeros_like(y)
        eps = root_eps * scale / size
        return (np.asarray(f(t, y + eps * v), dtype=float) - f0) / eps

    operator = LinearOperator((len(y), len(y)), matvec=product, dtype=float)
    # A fixed start (ARPACK's own is a random state shared by every ARPACK call of the
    # process: the estimate would depend on what ran before) and a few eigenvalues
    # rather than one, so that a cluster of nearly equal magnitudes does not stop it at
    # one below the largest.
    start = np.random.default_rng(STIFFNESS_EIGS_SEED).standard_normal(len(y))
    try:
        lam = eigs(operator, k=min(STIFFNESS_EIGS_K, len(y) - 2), which="LM", v0=start,
                   return_eigenvectors=False, tol=STIFFNESS_EIGS_TOL)
    except (ArpackNoConvergence, ArpackError):
        return math.nan
    return float(np.abs(lam).max())
