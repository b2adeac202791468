"""Post-processing of a run's samples: constraint residuals, invariants, the energy
balance, the requested extras (accelerations, multipliers, constraint forces, recovered
positions), the drift metrics and their growth exponents.

The energy balance (models with a potential or a kinetic energy): E = q_dot^T M q_dot / 2
+ V at the samples, the work W the integrator carried as a state (the power of every force
but -dV/dq, constraint forces included, with the explicit rates of M and V), and
B = E - E(t0) - W, which vanishes along the true motion. ``max_abs_energy_balance`` is
max |B|; ``max_rel_energy_balance`` is max |B| / (max T + max |V - V(0)| + max |W|), and
``max_rel_drift_<name>`` is max |I - I(0)| / (the change the visited range of states
would cause in I): each relative to the motion's own size of the quantity
(:mod:`cdyn.engine.run.relative_scales` says why and how)."""

from __future__ import annotations

import contextlib

import numpy as np

from cdyn.engine.formulations.constraint_velocity import REPARTITION_RATIO, choose_dependent
from cdyn.engine.numeric.dynamics import ConstrainedDynamics, DynamicsError
from cdyn.engine.numeric.initial import project
from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.run.drift import GrowthFit
from cdyn.engine.run.relative_scales import RelativeScales, relative


def post_process(spec, model: NumericModel, dynamics: ConstrainedDynamics, traj,
                  residuals=None, growth: dict | None = None,
                  energy0: float | None = None,
                  scales: RelativeScales | None = None, offset: int = 0) -> dict:
    """Residuals, invariants, the energy balance, requested extras and drift metrics at
    the samples.

    ``energy0`` is E at the start of the integration (W = 0 there); default E at the
    first sample.

    ``residuals(t, q, q_dot, p) -> (phi, [phi_dot; psi], invariants)`` evaluates all
    samples at once (the compiled backend's); without it they are evaluated one by one.
    ``growth`` (name -> GrowthFit) is updated with this block's residuals and drifts when
    given (the streamed caller fits across blocks); else the growth exponents are fitted
    here and added to the metrics. ``scales`` likewise gathers the relative metrics'
    scales across blocks (:func:`relative_metrics` turns them into metrics; ``offset`` is
    the run's index of this block's first sample); without it the relative metrics are
    computed here."""
    n, h = model.n, model.h
    p = dynamics.p
    N = len(traj.t)
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float).reshape(N, n)
    q_dot = np.asarray(traj.q_dot, dtype=float).reshape(N, n)
    phi = np.empty((N, h))
    vel = np.empty((N, model.m))
    inv = np.empty((N, len(model.invariant_names)))
    if residuals is not None and N:
        phi, vel, inv = residuals(t, q, q_dot, p)
    for i in range(N if residuals is None else 0):
        if h:
            phi[i] = model.phi(t[i], q[i], p)[0]
        if model.m:
            vel[i] = model.velocity_residual(t[i], q[i], q_dot[i], p)[0]
        if inv.shape[1]:
            inv[i] = model.invariants(t[i], q[i], q_dot[i], p)
    data = {"t": t, "q": q, "q_dot": q_dot, "holonomic": phi, "holonomic_rate": vel[:, :h],
            "nonholonomic": vel[:, h:], "invariants": inv}
    e0 = None  # E at the start of the integration, with the energy balance
    if model.has_energy:
        energy = np.asarray(model.energy_samples(t, q, q_dot, p), dtype=float).reshape(N)
        work = np.asarray(traj.work, dtype=float).reshape(-1)
        if len(work) != N:  # a run without the work state (should not happen): no balance
            work = np.full(N, np.nan)
        e0 = energy0 if energy0 is not None else (energy[0] if N else 0.0)
        data["energy"], data["work"] = energy, work
        data["energy_balance"] = energy - e0 - work
    extras = set(spec.output.include)
    contacts = getattr(dynamics, "contacts", None)  # unilateral rows (integrate.contact)
    at = _no_rows
    if contacts is not None and N:
        gap, active, force = contacts.samples(t, q, q_dot, traj.contact_changes)
        data.update(unilateral_gap=gap, unilateral_active=active.astype(np.int8),
                    unilateral_force=force)
        at = lambda i: contacts.at(active[i])  # noqa: E731  (sample i's active set)
    if "q_ddot" in extras:
        data["q_ddot"] = np.array([_safe(lambda i=i: _on(at(i), lambda: dynamics.acceleration(
            t[i], q[i], q_dot[i]).q_ddot), n) for i in range(N)]).reshape(N, n)
    if {"constraint_force", "multipliers"} & extras:
        # with unilateral rows: the active rows' forces are in A^T lambda; the multipliers
        # dataset keeps the bilateral rows' (the contact forces are unilateral_force)
        pairs = [_safe(lambda i=i: _on(at(i), lambda: dynamics.multipliers(
            t[i], q[i], q_dot[i])), None) for i in range(N)]
        lam = np.array([pr[0][:model.m] if pr is not None else np.full(model.m, np.nan)
                        for pr in pairs])
        qc = np.array([pr[1] if pr is not None else np.full(n, np.nan) for pr in pairs])
        if "multipliers" in extras:
            data["multipliers"] = lam.reshape(N, model.m)
        if "constraint_force" in extras:
            data["constraint_force"] = qc.reshape(N, n)
    if "q_recovered" in extras and h:
        data["q_recovered"] = _recover_positions(model, p, t, q)
    metrics = {}
    for key, arr in (("holonomic", phi), ("holonomic_rate", vel[:, :h]),
                     ("nonholonomic", vel[:, h:])):
        if arr.shape[1] and N:
            metrics[f"max_abs_{key}"] = float(np.max(np.abs(arr)))
            metrics[f"final_abs_{key}"] = float(np.max(np.abs(arr[-1])))
    own_scales = scales is None
    if own_scales:
        scales = RelativeScales(n, len(model.invariant_names), N)
    if N:
        update_scales(scales, model, p, t, q, q_dot, data, residuals,
                      scales.rows(offset, N), e0)
    if own_scales and N:
        metrics.update(relative_metrics(
            scales, model.invariant_names, np.max(np.abs(inv - inv[0]), axis=0),
            inv[0], _max_abs(data["energy_balance"]) if "energy_balance" in data else None))
    if N:
        own = growth is None
        if own:
            growth = growth_fits(model, t[0], t[-1])
        update_growth(growth, model, t, phi, vel, inv)
        if own:
            metrics.update(growth_metrics(growth))
    data["metrics"] = metrics
    return data



def update_scales(scales: RelativeScales, model: NumericModel, p, t, q, q_dot, data: dict,
                  residuals, rows: np.ndarray, energy0: float | None) -> None:
    """Add a block of samples to the relative metrics' scales: T = q_dot^T M q_dot / 2
    beside E and W at ``rows`` (``energy0``: E at the start, which the balance is
    relative to), and the invariants' gradients there."""
    if "energy" in data:
        kinetic = np.array([0.5 * q_dot[i] @ model.mass_matrix(t[i], q[i], p) @ q_dot[i]
                            for i in rows])
        scales.update_energy(kinetic, data["energy"][rows], data["work"][rows],
                             float(energy0))
    if model.invariant_names:
        if residuals is not None:
            def invariants(ts, qs, q_dots):
                return residuals(ts, qs, q_dots, p)[2]
        else:
            def invariants(ts, qs, q_dots):
                return np.array([model.invariants(ts[k], qs[k], q_dots[k], p)
                                 for k in range(len(ts))])
        def gradient(t_k, q_k, q_dot_k):
            return model.invariant_gradient(t_k, q_k, q_dot_k, p)

        scales.update_invariants(t, q, q_dot, invariants, rows, gradient)


def relative_metrics(scales: RelativeScales, names, max_drift, first, max_B) -> dict:
    """``max_rel_drift_<name>`` of each invariant (max |I - I(0)| over its scale; over
    max(|I(0)|, 1) for a run at rest, whose visited range is empty) and, with ``max_B``,
    the energy balance's two metrics."""
    out = {f"max_rel_drift_{name}": relative(float(max_drift[j]), scales.invariant_scale(j),
                                             max(abs(float(first[j])), 1.0))
           for j, name in enumerate(names)}
    if max_B is not None:
        out.update(balance_metrics(max_B, scales.energy_scale()))
    return out


def balance_metrics(max_B: float, scale: float) -> dict:
    """``max_abs_energy_balance`` (max |B|) and ``max_rel_energy_balance`` (max |B| over
    the energy scale max T + max |V - V(0)| + max |W|; over 1 for a run at rest)."""
    return {"max_abs_energy_balance": max_B,
            "max_rel_energy_balance": relative(max_B, scale)}


def _max_abs(x: np.ndarray) -> float:
    """max |x| (NaN counts as infinitely large)."""
    a = np.abs(np.asarray(x, dtype=float))
    return float(np.max(np.where(np.isnan(a), np.inf, a), initial=0.0))


def growth_fits(model: NumericModel, t0: float, t1: float) -> dict:
    """One GrowthFit per residual kind and invariant over the sampled span [t0, t1]."""
    h, u = model.h, model.u
    names = (["holonomic", "holonomic_rate"] if h else []) + (["nonholonomic"] if u else [])
    fits = {name: GrowthFit(t0, t1) for name in names}
    fits.update({f"drift_{name}": GrowthFit(t0, t1, from_first=True)
                 for name in model.invariant_names})
    return fits


def update_growth(growth: dict, model: NumericModel, t, phi, vel, inv) -> None:
    h = model.h
    blocks = {"holonomic": phi, "holonomic_rate": vel[:, :h], "nonholonomic": vel[:, h:]}
    blocks.update({f"drift_{name}": inv[:, j] for j, name in enumerate(model.invariant_names)})
    for name, fit in growth.items():
        fit.update(t, blocks[name])


def growth_metrics(growth: dict) -> dict:
    """growth_exponent_<name>: k of running max |v| ~ (t - t0)^k (cdyn.engine.run.drift)."""
    out = {}
    for name, fit in growth.items():
        k = fit.exponent()
        if k is not None:
            out[f"growth_exponent_{name}"] = k
    return out


def _no_rows(i):
    """No active set to choose (a spec without unilateral rows)."""
    return contextlib.nullcontext()


def _on(context, fn):
    """fn() inside ``context`` (a sample's active set of unilateral rows)."""
    with context:
        return fn()


def _safe(fn, n):
    """fn(), or NaN (n entries; None when n is None) where Eq. (5) cannot be evaluated."""
    try:
        return fn()
    except DynamicsError:
        return np.full(n, np.nan) if n is not None else None


def _recover_positions(model: NumericModel, p, t, q) -> np.ndarray:
    """The paper's Fig. 2d: dependent positions recomputed from phi = 0 with the independent
    ones held. The dependent set is chosen from phi_q by column pivoting at the first sample
    and kept, unless it degrades (sigma_min(phi_q[:, D]) < REPARTITION_RATIO |phi_q|)."""
    out = q.copy()
    dep = None
    for i in range(len(t)):
        _, J = model.phi(t[i], q[i], p)
        if dep is None or np.linalg.svd(J[:, dep], compute_uv=False).min() < \
                REPARTITION_RATIO * np.linalg.norm(J, 2):
            dep = choose_dependent(J)
        if not len(dep):
            continue
        free = np.zeros(model.n, dtype=bool)
        free[dep] = True

        def residual(x, i=i, dep=dep):
            full = q[i].copy()
            full[dep] = x
            F, Jf = model.phi(t[i], full, p)
            return F, Jf[:, dep]

        x, _ = project(residual, q[i][dep])
        out[i, dep] = x
    return out



#: Samples (spread evenly, first and last included) at which the constraint gradients are
#: evaluated for the residual tolerances: their scale, not their history, is needed, and a
#: bounded number keeps the check's cost independent of the number of samples.
RESIDUAL_SCALE_SAMPLES = 33
#: A constraint whose largest residual exceeds this many times its tolerance is reported
#: as a warning (the run's status does not change).
RESIDUAL_WARN_FACTOR = 100.0


def residual_tolerances(model: NumericModel, p, t, q, q_dot, rtol: float, atol: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The residual each constraint may carry given the integration tolerance.

    A state within the tolerance of the true one differs from it by
    |dq_j| <= atol + rtol * q_typ_j (q_typ_j = max |q_j| over the samples), and likewise
    for the velocities. To first order that moves phi_i by at most
    sum_j |d phi_i / d q_j| (atol + rtol q_typ_j), and the velocity-level residual
    g_k = [phi_dot; psi]_k by sum_j |A_kj| (atol + rtol q_dot_typ_j) through the velocities
    (A = d g / d q_dot): these are the tolerances. The gradients are their largest
    magnitudes over RESIDUAL_SCALE_SAMPLES samples; a tolerance is never below atol.

    Parameters
    ----------
    t : ndarray (N,); q, q_dot : (N, n) arrays or ArraySpools of the samples

    Returns
    -------
    tol_phi : ndarray (h,)
    tol_g : ndarray (m,)
        The holonomic rate rows first, then the nonholonomic ones.
    """
    n, h, m = model.n, model.h, model.m
    N = len(t)
    q_typ, v_typ = _column_max_abs(q, n), _column_max_abs(q_dot, n)
    grad_phi, grad_g = np.zeros((h, n)), np.zeros((m, n))
    # sorted(set()) rather than np.unique, which imports numpy.ma (20-40 ms of a warm run)
    rows = sorted(set(np.linspace(0, N - 1, min(N, RESIDUAL_SCALE_SAMPLES)).astype(int)))
    batched = getattr(model, "constraint_jacobian_max", None)  # the compiled library's
    if batched is not None and rows:  # the same maxima (large ones sparse: O(nnz) below)
        grad_phi, grad_g = batched(np.array([float(t[i]) for i in rows]),
                                   np.array([_row(q, i, n) for i in rows]),
                                   np.array([_row(q_dot, i, n) for i in rows]), p)
    for i in rows if batched is None else ():
        qi, vi = _row(q, i, n), _row(q_dot, i, n)
        if h:
            grad_phi = np.fmax(grad_phi, np.abs(model.phi(float(t[i]), qi, p)[1]))
        if m:
            grad_g = np.fmax(grad_g, np.abs(model.velocity_residual(float(t[i]), qi, vi,
                                                                     p)[1]))
    tol_phi = grad_phi @ (atol + rtol * q_typ)
    tol_g = grad_g @ (atol + rtol * v_typ)
    return np.maximum(tol_phi, atol), np.maximum(tol_g, atol)


def residual_check(model: NumericModel, p, data: dict, rtol: float, atol: float,
                   formulation: str) -> tuple[dict, str]:
    """(metrics, warning): the largest ratio of residual to tolerance
    (:func:`residual_tolerances`) per kind as ``max_residual_ratio_<kind>``, and a warning
    naming the constraints beyond RESIDUAL_WARN_FACTOR times their tolerance ("" when none).
    """
    t = np.asarray(data["t"][:] if not hasattr(data["t"], "read") else
                   data["t"].read(0, len(data["t"]))[:, 0], dtype=float)
    if not len(t) or not model.m:
        return {}, ""
    tol_phi, tol_g = residual_tolerances(model, p, t, data["q"], data["q_dot"], rtol, atol)
    h = model.h
    kinds = (("holonomic", "phi", tol_phi), ("holonomic_rate", "phi_dot", tol_g[:h]),
             ("nonholonomic", "psi", tol_g[h:]))
    metrics, bad = {}, []
    for key, symbol, tol in kinds:
        if not len(tol):
            continue
        worst = _column_max_abs(data[key], len(tol))
        ratio = worst / tol
        metrics[f"max_residual_ratio_{key}"] = float(np.max(ratio))
        for i in np.flatnonzero(~(ratio <= RESIDUAL_WARN_FACTOR)):
            bad.append(f"{symbol}[{i}] {worst[i]:.2e} = {ratio[i]:.3g} x its tolerance "
                       f"{tol[i]:.2e}")
    if not bad:
        return metrics, ""
    remedy = ("the standard formulation does not enforce the constraints; the default "
              "(auto) projects the state onto them" if formulation == "standard" else
              "tighten rtol/atol")
    return metrics, (f"WARNING: constraint residuals beyond {RESIDUAL_WARN_FACTOR:g} x their "
                     f"tolerance (atol + rtol |q|, scaled by the constraint gradient): "
                     f"{'; '.join(bad)} ({remedy})")


def _column_max_abs(arr, width: int) -> np.ndarray:
    """max |arr[:, j]| over the rows of an (N, width) array or ArraySpool (NaN counts as
    infinitely large)."""
    out = np.zeros(width)
    if not hasattr(arr, "read"):
        block = np.abs(np.asarray(arr, dtype=float).reshape(-1, width))
        return np.where(np.isnan(block), np.inf, block).max(axis=0, initial=0.0)
    step = 65536
    for a in range(0, len(arr), step):
        block = np.abs(arr.read(a, min(len(arr), a + step)).reshape(-1, width))
        out = np.maximum(out, np.where(np.isnan(block), np.inf, block).max(axis=0,
                                                                           initial=0.0))
    return out


def _row(arr, i: int, width: int) -> np.ndarray:
    """Row i of an (N, width) array or ArraySpool."""
    if hasattr(arr, "read"):
        return np.asarray(arr.read(i, i + 1), dtype=float).reshape(width)
    return np.asarray(arr[i], dtype=float).reshape(width)
