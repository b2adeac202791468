"""Unilateral rows g(q, t) >= 0 on the Python driver: impacts, contact, release, Zeno.

A row is **free** while g > 0 and **active** while held at g = 0 (then it is one more
bilateral row of Eq. (5): :meth:`Contacts.install` appends G to A and -rest to b, and the
rank of A is recalibrated at every change of the active set).

Each accepted step is searched (:meth:`Contacts.find`) at its ends and PROBES points of
its dense output: a free row crossing from g > 0 to g <= 0 is an **impact**, an active row
whose release function s = Lam - g_ddot (force minus gap acceleration of the
acceleration-level complementarity problem: positive while the row pushes, negative when
it would separate) crosses zero is a **release**; the earliest is located by Brent's
method on the interpolant and the step is cut there (the driver restarts the integrator).
A group of dependent active rows (:func:`~cdyn.engine.integrate.lcp.dependent_groups`:
their forces can be shared in many ways) has one release function, the sum of its rows'
s, and is released as a whole; at a release every other row whose force is zero there
with a rising gap acceleration is released too (:meth:`Contacts._separating`).

The impact law (:meth:`Contacts.apply`) is Gauss's principle for impulses with
inequalities (:mod:`cdyn.engine.integrate.lcp`) over the rows at contact, with
g_dot+ >= -e g_dot-. A row whose rebound would rise less than its gap tolerance (apex
g_dot+^2 / (2 |g_ddot|) <= atol + rtol scale), and every row hit with e = 0, becomes
active; the same complementarity problem at the acceleration level keeps only those that
push. A bouncing sequence of one row that has become geometric (the last inter-impact
times in a constant ratio r < 1: Zeno) dates its contact event at the extrapolated
accumulation time t_k + dt_k r / (1 - r).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from cdyn.engine.integrate.events import EventRecord
from cdyn.engine.integrate.lcp import dependent_groups, gauss_with_inequalities
from cdyn.engine.integrate.unilateral_rows import UnilateralRows
from cdyn.engine.spec.event_kinds import CONTACT, IMPACT, RELEASE

#: Interior points of each step at which gaps and release functions are probed.
PROBES = 4
#: Brent's tolerances on t (as the events': a few ulps of t and of the step).
ROOT_RTOL = 4 * np.finfo(float).eps
#: The ratio test of a geometric impact sequence: two successive ratios of inter-impact
#: times agreeing to this relative difference (a bouncing ball's are equal to rounding).
ZENO_RATIO_RTOL = 1e-3
#: The first step after an impact spans at most this fraction of the predicted flight
#: 2 g_dot+ / |g_ddot| (so that the next step starts with g > 0 and the landing is seen).
FLIGHT_FIRST_STEP = 0.25
#: A gap acceleration (slack) of a row in a dependency group at most this fraction of the
#: problem's acceleration scale is zero: a row held at g = 0 by the other active rows has
#: slack 0 to rounding only, and must not be dropped for a rounding-positive slack.
SLACK_RTOL = np.sqrt(np.finfo(float).eps)
#: At a release, the complementarity problem is re-solved this fraction of max(|t|, 1)
#: later along the state's Taylor line: a row whose force is zero at the release (its
#: own zero-crossing or another's at the same instant) separates there when its gap
#: acceleration turns positive.
RELEASE_LOOKAHEAD = np.sqrt(np.finfo(float).eps)


@dataclass
class Transition:
    """The earliest impact or release of a step: its time and rows (``kind``)."""

    t: float
    kind: str
    row: int


def contacts_of(formulation, rows: UnilateralRows, rtol: float, atol: float) -> Contacts:
    """The :class:`Contacts` of a run's integration: an earlier segment's (a checkpointed
    run goes on with its active set, impact history and pending Zeno contacts), else a
    new one, restored from ``formulation.dynamics.contacts_saved`` when a resumed run left
    a checkpoint's :meth:`Contacts.snapshot` there."""
    dynamics = formulation.dynamics
    earlier = getattr(dynamics, "contacts", None)
    if earlier is not None and earlier.rows is rows:
        return earlier
    contacts = Contacts(rows, formulation, rtol, atol)
    saved = getattr(dynamics, "contacts_saved", None)
    if saved is not None:
        contacts.restore(saved)
        dynamics.contacts_saved = None
    return contacts


class Contacts:
    """The state of the unilateral rows along one run (see the module).

    Parameters
    ----------
    rows : UnilateralRows
    formulation : Formulation
        Its dynamics gains the active rows (:meth:`install`).
    rtol, atol : float
        The run's tolerances (the gap tolerance and the rebound cut-off follow them).
    """

    def __init__(self, rows: UnilateralRows, formulation, rtol: float, atol: float):
        self.rows, self.formulation = rows, formulation
        self.dynamics, self.model = formulation.dynamics, formulation.model
        self.p = self.dynamics.p
        self.rtol, self.atol = rtol, atol
        self.k = len(rows.names)
        self.active = np.zeros(self.k, dtype=bool)
        self.scale = np.ones(self.k)
        self.history: list[list[float]] = [[] for _ in range(self.k)]
        self.pending: list[tuple[float, int]] = []  # Zeno contacts dated later
        self.t_left, self.g_left, self.s_left = np.nan, np.zeros(self.k), np.zeros(self.k)
        self.max_first_step: float | None = None
        self.acc_scale = 1.0  # of the last contact problem (contact_problem)
        self.m0 = self.model.m
        self._base_terms = None
        #: The active set a resumed run starts from (:meth:`restore`), installed by
        #: :meth:`start`.
        self._resumed: np.ndarray | None = None
        self.install()

    # --- checkpoints ----------------------------------------------------------------------
    def snapshot(self) -> dict:
        """What a checkpoint keeps of the rows' state at a boundary: ``active`` (k,),
        each row's impact ``history`` since its last contact (the Zeno ratio test) and
        the ``pending`` Zeno contacts (t, row)."""
        return {"active": self.active.copy(),
                "history": [list(times) for times in self.history],
                "pending": list(self.pending)}

    def restore(self, saved: dict) -> None:
        """Go on from a :meth:`snapshot` (a run resumed in a new process): the active
        set is installed at the next :meth:`start`."""
        self._resumed = np.asarray(saved["active"], dtype=bool).copy()
        self.history = [list(map(float, times)) for times in saved["history"]]
        self.pending = [(float(t), int(i)) for t, i in saved["pending"]]

    # --- the active rows in Eq. (5) -------------------------------------------------------
    def install(self) -> None:
        """Make the dynamics' A and b gain the active rows (G, -rest)."""
        dyn = self.dynamics
        previous = getattr(dyn, "contacts", None)  # an earlier segment's (checkpoints)
        base = previous._base_terms if previous is not None else \
            (dyn._evaluate_terms or dyn.model.dynamics)
        self._base_terms = base
        n, m0 = dyn.n, self.m0

        def terms(t, q, q_dot, p):
            M, Q, A, b = base(t, q, q_dot, p)
            if not self.active.any():
                return M, Q, A, b
            G, _ = self.rows.jacobian(t, q)
            rest = self.rows.rest(t, q, q_dot)
            on = self.active
            A = np.vstack([np.asarray(A, dtype=float).reshape(m0, n), G[on]])
            b = np.concatenate([np.asarray(b, dtype=float).reshape(m0), -rest[on]])
            return M, Q, A, b

        dyn._evaluate_terms = terms
        dyn.contacts = self  # the post-processing evaluates each sample on its active set

    @contextlib.contextmanager
    def at(self, active):
        """The dynamics on the active set ``active`` (bool (k,)) inside the block (the
        post-processing's samples; the calibration is left as it is)."""
        saved, m = self.active, self.dynamics.m
        self.active = np.asarray(active, dtype=bool)
        self.dynamics.m = self.m0 + int(self.active.sum())
        try:
            yield
        finally:
            self.active, self.dynamics.m = saved, m

    def samples(self, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray, changes: list
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At N samples: the gaps (N, k), the active set (N, k) (the set in force at each
        sample: a change at t_c applies after it) and the contact forces (N, k)."""
        N = len(t)
        gap, active, force = np.zeros((N, self.k)), np.zeros((N, self.k), dtype=bool), \
            np.zeros((N, self.k))
        when = [c[0] for c in changes]
        for i in range(N):
            gap[i] = self.rows.gap(t[i], q[i])
            j = max(int(np.searchsorted(when, t[i], side="left")) - 1, 0)
            active[i] = changes[j][1] if changes else False
            if active[i].any():
                force[i] = self.contact_forces(t[i], q[i], q_dot[i], active[i])
        return gap, active, force

    def _set_active(self, t: float, q: np.ndarray, q_dot: np.ndarray, active) -> None:
        self.active = np.array(active, dtype=bool)
        self.dynamics.m = self.m0 + int(self.active.sum())
        self.dynamics.calibrate_rank(t, q, q_dot)

    def base_terms(self, t, q, q_dot):
        """M (n, n), Q (n,), A (m0, n), b (m0,) of the bilateral rows alone."""
        n, m0 = self.dynamics.n, self.m0
        M, Q, A, b = self._base_terms(t, q, q_dot, self.p)
        return (np.asarray(M, dtype=float).reshape(n, n), np.asarray(Q, dtype=float).reshape(n),
                np.asarray(A, dtype=float).reshape(m0, n), np.asarray(b, dtype=float).reshape(m0))

    def tolerance(self) -> np.ndarray:
        """The gap tolerance of each row: atol + rtol * scale (k,)."""
        return self.atol + self.rtol * self.scale

    # --- the acceleration-level problem --------------------------------------------------
    def contact_problem(self, t, q, q_dot, rows: np.ndarray):
        """Gauss's principle for q_ddot with g_ddot >= 0 on ``rows`` (bool (k,)): the
        GaussSolution (``lam``: the rows' forces, ``slack``: their gap accelerations)."""
        M, Q, A, b = self.base_terms(t, q, q_dot)
        G, _ = self.rows.jacobian(t, q)
        rest = self.rows.rest(t, q, q_dot)
        x0 = np.linalg.solve(M, Q)
        # the scale the slack tolerance is relative to (SLACK_RTOL)
        self.acc_scale = 1.0 + float(np.abs(rest[rows]).max(initial=0.0)) + \
            float(np.abs(G[rows] @ x0).max(initial=0.0))
        return gauss_with_inequalities(M, x0, A, b, G[rows], -rest[rows])

    def groups(self, t, q, rows: np.ndarray) -> np.ndarray:
        """The dependency group of each of ``rows`` (bool (k,)) at q (int, -1: none;
        :func:`~cdyn.engine.integrate.lcp.dependent_groups`)."""
        M, _, A, _ = self.base_terms(t, q, np.zeros(self.dynamics.n))
        G, _ = self.rows.jacobian(t, q)
        return dependent_groups(M, A, G[rows])

    def release_values(self, t, q, q_dot) -> np.ndarray:
        """s = Lam - g_ddot per row (k,), over the active rows (0 on the free ones).

        A group of dependent rows shares one value, the sum of its forces minus the sum
        of its gap accelerations: the split of a force among dependent rows is not
        unique, and the group stops holding only where every row's force is zero with
        a positive gap acceleration (that sum's sign change)."""
        s = np.zeros(self.k)
        if self.active.any():
            sol = self.contact_problem(t, q, q_dot, self.active)
            own = sol.lam - sol.slack
            labels = self.groups(t, q, self.active)
            for label in set(labels[labels >= 0].tolist()):
                own[labels == label] = own[labels == label].sum()
            s[self.active] = own
        return s

    def contact_forces(self, t, q, q_dot, active) -> np.ndarray:
        """The contact force (multiplier) of each row at a state (k,): 0 on free rows."""
        f = np.zeros(self.k)
        active = np.asarray(active, dtype=bool)
        if active.any():
            f[active] = self.contact_problem(t, q, q_dot, active).lam
        return f

    # --- the start ------------------------------------------------------------------------
    def start(self, t0: float, y0: np.ndarray) -> tuple[np.ndarray, list[EventRecord]]:
        """The active set at the start (rows at g = 0 that the contact problem keeps), an
        impact first where a row at g = 0 approaches; (y0, records)."""
        q, q_dot = self.formulation.state(t0, y0)
        if self._resumed is not None:  # the active set of the checkpoint resumed from
            self._set_active(t0, q, q_dot, self._resumed)
            self._resumed = None
        g = self.rows.gap(t0, q)
        G, g_t = self.rows.jacobian(t0, q)
        self.scale = np.maximum(np.abs(g) + np.abs(G) @ np.abs(q), 1.0)
        touching = g <= self.tolerance()
        records: list[EventRecord] = []
        y = y0
        g_dot = G @ q_dot + g_t
        approaching = touching & ~self.active & (g_dot < 0)
        touching &= g_dot <= self.tolerance()  # a row leaving at the start stays free
        if approaching.any():
            y, records = self.apply(Transition(t0, IMPACT, int(np.flatnonzero(
                approaching)[0])), t0, y0)
        else:
            self._activate(t0, y0, touching & ~self.active, records)
        self.reset(t0, y)
        return y, records

    def _activate(self, t, y, candidates, records) -> None:
        """Make ``candidates`` active where the contact problem keeps them (force > 0 or
        zero gap acceleration), with a contact event each."""
        q, q_dot = self.formulation.state(t, y)
        trial = self.active | candidates
        if trial.any():
            sol = self.contact_problem(t, q, q_dot, trial)
            keep = np.zeros(self.k, dtype=bool)
            # a row of a dependency group may be held at g = 0 by the others: its slack
            # is zero to rounding only (an independent row's slack is exact)
            zero = np.where(self.groups(t, q, trial) >= 0, SLACK_RTOL * self.acc_scale, 0.0)
            keep[trial] = ~((sol.lam <= 0) & (sol.slack > zero))
            trial = keep
        for i in np.flatnonzero(trial & ~self.active):
            records.append(EventRecord(float(t), self.rows.names[i], CONTACT,
                                       np.array(q, dtype=float), np.array(q_dot, dtype=float)))
        if (trial != self.active).any() or not self.dynamics.calibration:
            self._set_active(t, q, q_dot, trial)

    def reset(self, t: float, y: np.ndarray) -> None:
        """The state the next step starts from."""
        q, q_dot = self.formulation.state(t, y)
        self.t_left = float(t)
        self.g_left = self.rows.gap(t, q)
        self.s_left = self.release_values(t, q, q_dot)

    # --- each step ------------------------------------------------------------------------
    def find(self, t_right: float, y_right: np.ndarray, dense) -> Transition | None:
        """The earliest impact or release in the step from the last state to
        (t_right, y_right) (None: none; the right end becomes the next left end)."""
        state, rows = self.formulation.state, self.rows
        t_left = self.t_left
        interp = dense()
        inner = t_left + (t_right - t_left) * np.arange(1, PROBES + 1) / (PROBES + 1)
        times = np.concatenate(([t_left], inner, [t_right]))
        ys = [None, *(interp(s) for s in inner), y_right]
        states = [state(s, yy) for s, yy in zip(times[1:], ys[1:], strict=True)]
        g = [self.g_left] + [rows.gap(s, x[0]) for s, x in zip(times[1:], states, strict=True)]
        s_val = [self.s_left] + [self.release_values(s, *x)
                                 for s, x in zip(times[1:], states, strict=True)]
        best: Transition | None = None
        for i in range(self.k):
            series, kind = ([v[i] for v in s_val], RELEASE) if self.active[i] else \
                ([v[i] for v in g], IMPACT)
            for j in range(len(times) - 1):
                if series[j] > 0 >= series[j + 1]:
                    t_root = self._root(i, kind, interp, times[j], times[j + 1],
                                        series[j], series[j + 1], t_right, y_right)
                    if best is None or t_root < best.t:
                        best = Transition(t_root, kind, i)
                    break
        self.t_left, self.g_left, self.s_left = float(t_right), g[-1], s_val[-1]
        return best

    def _root(self, i, kind, interp, a, b, f_a, f_b, t_right, y_right) -> float:
        from scipy.optimize import brentq

        if f_b == 0:
            return b
        state = self.formulation.state

        def f(s):
            if s == a:
                return f_a
            if s == b:
                return f_b
            yy = y_right if s == t_right else interp(s)
            q, q_dot = state(s, yy)
            return float(self.rows.gap(s, q)[i]) if kind == IMPACT else \
                float(self.release_values(s, q, q_dot)[i])

        return brentq(f, a, b, xtol=ROOT_RTOL * (b - a) + np.finfo(float).tiny,
                      rtol=ROOT_RTOL)

    def due(self, t_right: float, dense, t_cut: float | None) -> list[EventRecord]:
        """The Zeno contacts dated at or before min(t_right, t_cut), at the interpolant's
        state."""
        limit = t_right if t_cut is None else min(t_right, t_cut)
        out, keep = [], []
        for t_c, i in self.pending:
            if t_c <= limit:
                q, q_dot = self.formulation.state(t_c, dense()(t_c))
                out.append(EventRecord(float(t_c), self.rows.names[i], CONTACT,
                                       np.array(q, dtype=float), np.array(q_dot, dtype=float)))
            else:
                keep.append((t_c, i))
        self.pending = keep
        return out

    # --- transitions ----------------------------------------------------------------------
    def apply(self, tr: Transition, t: float, y: np.ndarray
              ) -> tuple[np.ndarray, list[EventRecord]]:
        """The state after the transition ``tr`` at ``t`` (y: the state before), and its
        events (impact; contact of the rows that became active; release)."""
        form, rows = self.formulation, self.rows
        q, v_minus = (np.array(x, dtype=float) for x in form.state(t, y))
        work = form.work(y) or 0.0
        records: list[EventRecord] = []
        self.max_first_step = None
        if tr.kind == RELEASE:
            before = self.active.copy()
            self._set_active(t, q, v_minus,
                             before & ~self._separating(t, q, v_minus, tr.row))
            self._activate(t, y, np.zeros(self.k, dtype=bool), records)
            released = np.flatnonzero(before & ~self.active)
            for i in sorted(released, key=lambda i: i != tr.row):  # the located row first
                records.append(EventRecord(float(t), rows.names[i], RELEASE, q.copy(),
                                           v_minus.copy()))
            return y, records
        g = rows.gap(t, q)
        G, g_t = rows.jacobian(t, q)
        g_dot = G @ v_minus + g_t
        contact = self.active.copy()
        contact[tr.row] = True
        contact |= (g <= self.tolerance()) & (g_dot < 0)
        e = np.where(self.active, 0.0, rows.restitution)
        M = self.model.mass_matrix(t, q, self.p)
        res, J = self.model.velocity_residual(t, q, v_minus, self.p)
        sol = gauss_with_inequalities(M, v_minus, J, J @ v_minus - res, G[contact],
                                      -e[contact] * np.minimum(g_dot[contact], 0) - g_t[contact])
        v_plus = sol.x
        lam = np.zeros(self.k)
        lam[contact] = sol.lam
        g_dot_plus = G @ v_plus + g_t
        # the free gap acceleration after the impact (bilateral rows only): the rebound's
        # apex g_dot+^2 / (2 |g_ddot|) against the gap tolerance decides rest or flight
        M_, Q_, A_, b_ = self.base_terms(t, q, v_plus)
        free_acc = gauss_with_inequalities(M_, np.linalg.solve(M_, Q_), A_, b_,
                                           np.zeros((0, len(q))), np.zeros(0)).x
        g_ddot = G @ free_acc + rows.rest(t, q, v_plus)
        falling_back = g_ddot < 0
        apex = np.where(falling_back, g_dot_plus ** 2 / (2 * np.abs(g_ddot) + 1e-300), np.inf)
        rests = contact & ((e == 0) | (falling_back & (apex <= self.tolerance())) |
                           (g_dot_plus <= 0))
        for i in np.flatnonzero(contact & ~self.active):
            self.history[i].append(float(t))
        if rests.any() and (g_dot_plus[rests] != 0).any():
            # a rebound below the cut-off is stopped: the velocity onto the active set
            H = G[rests]
            v_plus = gauss_with_inequalities(
                M, v_plus, np.vstack([J, H]), np.concatenate([J @ v_minus - res,
                                                              -g_t[rests]]),
                np.zeros((0, len(q))), np.zeros(0)).x
        delta_T = 0.5 * float(v_plus @ M @ v_plus - v_minus @ M @ v_minus)
        y_new = form.restart(t, q, v_plus, work + delta_T)
        for i in np.flatnonzero(contact & ~self.active):
            if lam[i] > 0 or i == tr.row:
                records.append(EventRecord(float(t), rows.names[i], IMPACT, q.copy(),
                                           v_plus.copy()))
        self.last_impact = {"delta_T": delta_T, "lam": lam.copy(), "contact": contact.copy()}
        newly = rests & ~self.active
        before = len(records)
        self._activate(t, y_new, newly, records)
        for r in range(before, len(records)):  # a Zeno sequence's contact: extrapolated
            i = rows.names.index(records[r].name)
            t_inf = self._accumulation(i)
            if t_inf is not None and t_inf > t:
                self.pending.append((t_inf, i))
                records[r] = None
            self.history[i] = []
        records = [r for r in records if r is not None]
        leaving = contact & ~self.active & (g_dot_plus > 0) & (g_ddot < 0)
        if leaving.any():
            flight = 2 * g_dot_plus[leaving] / np.abs(g_ddot[leaving])
            self.max_first_step = FLIGHT_FIRST_STEP * float(flight.min())
        return y_new, records

    def _separating(self, t: float, q: np.ndarray, q_dot: np.ndarray, row: int
                    ) -> np.ndarray:
        """The active rows released at a release of ``row`` at t (bool (k,)): ``row`` and
        its dependency group, and every active row that the complementarity problem,
        re-solved RELEASE_LOOKAHEAD later along the Taylor line of the held motion, gives
        zero force and a positive gap acceleration (rows whose forces cross zero at the
        same instant: at t itself each has force ~0 and gap acceleration ~0)."""
        on = self.active
        labels = np.full(self.k, -1)
        labels[on] = self.groups(t, q, on)
        out = np.zeros(self.k, dtype=bool)
        out[row] = True
        if labels[row] >= 0:
            out |= labels == labels[row]
        q_ddot = self.contact_problem(t, q, q_dot, on).x
        dt = RELEASE_LOOKAHEAD * max(abs(t), 1.0)
        t_a, q_a, v_a = t + dt, q + dt * q_dot + 0.5 * dt ** 2 * q_ddot, q_dot + dt * q_ddot
        sol = self.contact_problem(t_a, q_a, v_a, on)
        lifting = np.zeros(self.k, dtype=bool)
        lifting[on] = (sol.lam <= 0) & (sol.slack > SLACK_RTOL * self.acc_scale * dt)
        return out | lifting

    def _accumulation(self, i: int) -> float | None:
        """The accumulation time t_j + dt_j r / (1 - r) of row i's impacts (None: they
        are not geometric). r and t_j come from the latest two successive ratios of
        inter-impact times that agree (ZENO_RATIO_RTOL): the last impacts, at rebounds
        near the tolerances' scale, are located less accurately than the earlier ones."""
        times = self.history[i]
        if len(times) < 4:
            return None
        d = np.diff(times)
        ratios = d[1:] / d[:-1]  # ratios[j] = d[j + 1] / d[j]
        for j in range(len(ratios) - 1, 0, -1):
            r1, r2 = ratios[j - 1], ratios[j]
            if 0 < r2 < 1 and abs(r2 - r1) <= ZENO_RATIO_RTOL * r2:
                return times[j + 2] + d[j + 1] * r2 / (1 - r2)
        return None

    # --- the drift of the active rows ------------------------------------------------------
    def project(self, t: float, y: np.ndarray) -> np.ndarray:
        """y with q moved onto phi = 0, g_active = 0 and q_dot onto the velocity rows and
        G_active q_dot + g_t = 0 (M-weighted nearest points); W is kept."""
        from cdyn.engine.numeric.newton import project

        form, model, rows, p = self.formulation, self.model, self.rows, self.p
        n, on = self.dynamics.n, self.active

        def positions(x):
            phi, phi_q = model.phi(t, x, p)
            G, _ = rows.jacobian(t, x)
            return np.concatenate([phi, rows.gap(t, x)[on]]), np.vstack([phi_q, G[on]])

        q, q_dot = (np.array(x, dtype=float) for x in form.state(t, y))
        q, _ = project(positions, q, model.mass_matrix(t, q, p))
        G, g_t = rows.jacobian(t, q)

        def velocities(v):
            res, J = model.velocity_residual(t, q, v, p)
            return np.concatenate([res, G[on] @ v + g_t[on]]), np.vstack([J, G[on]])

        q_dot, _ = project(velocities, q_dot, model.mass_matrix(t, q, p))
        out = y.copy()
        out[:n], out[n:2 * n] = q, q_dot
        return out
