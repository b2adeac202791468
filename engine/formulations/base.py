"""The common interface of the first-order formulations of Eq. (5).

A formulation decides what the integrator's state vector y holds and how q and q_dot
are recovered from it. The paper (Sec. 2, before Eq. 129) explains why the choice
matters: the "shadow" equation q1_ddot = 0 of every holonomic constraint is
Lyapunov-unstable, so the naive state [q, q_dot] lets constraint errors grow.

To add a formulation: write one module with a subclass of :class:`Formulation` and add
it to ``FORMULATIONS`` in ``__init__.py``.

The work W of the energy balance: when the model has an energy (a `potential` or a
`kinetic_energy`), every formulation appends one state, W, as the last entry of y, with
dW/dt = w0 + (M q_dot) . q_ddot (:meth:`ConstrainedDynamics.work_rate`). It is integrated
with the rest (and in the integrator's error control, so that the balance E - E(0) - W
measures the real integration error), feeds nothing back into the motion, and is never
touched by a projection or a restart.

Its error is controlled on the energy's scale, not on W's own: W of a conservative run is
~0, and ``atol`` on it (the positions get ``atol + rtol |q|``) would hold the energy to
``atol`` absolute and take twice the steps on the 3-link chain. So y holds W / sigma with
sigma = max(S rtol, atol) / atol (:meth:`Formulation.scale_work`, S from
:func:`energy_scale` at the start): the solver's ``atol + rtol |y|`` on it is
``max(S rtol, atol) + rtol |W|`` on W, the size of the error the state's tolerance puts
into E.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from cdyn.engine.numeric.dynamics import ConstrainedDynamics


class Formulation(ABC):
    """A first-order form dy/dt = f(t, y) of the constrained equation of motion.

    Parameters
    ----------
    dynamics : ConstrainedDynamics
        Evaluates Eq. (5) (and the constraints through ``dynamics.model``).
    """

    #: Registry name (the value of `simulate.formulation`).
    name: ClassVar[str]
    #: One sentence for results and reports.
    description: ClassVar[str]
    #: Whether :meth:`after_step` may change the state (the driver then re-syncs the solver).
    modifies_state: ClassVar[bool] = False
    #: Whether y is the full [q, q_dot] (and W), so that :meth:`initial` maps any
    #: sampled (q, q_dot) to the state the run integrated, with no choice of its own
    #: (the stiffness check rebuilds a run's states from its samples this way).
    full_state: ClassVar[bool] = False

    def __init__(self, dynamics: ConstrainedDynamics, options=None):
        self.dynamics = dynamics
        self.model = dynamics.model
        self.n = dynamics.n
        self.options = options
        #: 1 when y ends with the work W of the energy balance, else 0.
        self.nw = 1 if getattr(self.model, "has_energy", False) else 0
        #: sigma: y holds W / sigma (see the module; 1 until :meth:`scale_work`).
        self.work_scale = 1.0

    def scale_work(self, t0: float, q0: np.ndarray, q_dot0: np.ndarray, rtol: float,
                   atol: float) -> None:
        """Choose sigma for a run of these tolerances from its initial state (before
        :meth:`initial`; kept for the whole run, restarts and checkpoints included)."""
        if self.nw and atol > 0:
            S = energy_scale(self.model, self.dynamics.p, t0, q0, q_dot0)
            self.work_scale = max(S * rtol, atol) / atol

    @abstractmethod
    def initial(self, t0: float, q0: np.ndarray, q_dot0: np.ndarray,
                work: float = 0.0) -> np.ndarray:
        """The integrator's initial state y0 from a consistent (q0, q_dot0), with W =
        ``work`` when the balance is kept (a restart carries its W on)."""

    def work(self, y: np.ndarray) -> float | None:
        """W held by y (None when no balance is kept)."""
        return float(y[-1]) * self.work_scale if self.nw else None

    def sensitivities(self, y: np.ndarray) -> np.ndarray | None:
        """The forward sensitivities (k, 2n) held by y; None: the run integrates none
        (cdyn.engine.formulations.sensitivity)."""
        return None

    def _with_work(self, parts: list, work: float) -> np.ndarray:
        """np.concatenate(parts), with W (as W / sigma) appended when the balance is kept."""
        return np.concatenate(parts + [[float(work) / self.work_scale]] if self.nw else parts)

    def _work_rate(self, t, q, q_dot, acc) -> list:
        """[dW/dt / sigma] when the balance is kept, else [] (to append to dy/dt)."""
        if not self.nw:
            return []
        return [self.dynamics.work_rate(t, q, q_dot, acc) / self.work_scale]

    @abstractmethod
    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt at (t, y)."""

    @abstractmethod
    def state(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q (n,), q_dot (n,)) represented by y."""

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray | None:
        """d f / d y (analytic), or None when this formulation has none (the implicit
        methods then use finite differences)."""
        return None

    @property
    def has_jacobian(self) -> bool:
        return False

    def after_step(self, t: float, y: np.ndarray) -> np.ndarray | None:
        """A corrected state after an accepted step, or None to keep y."""
        return None

    def needs_restart(self, t: float, y: np.ndarray) -> bool:
        """True when the state layout must be re-chosen (the driver restarts from
        :meth:`state`)."""
        return False

    def restart(self, t: float, q: np.ndarray, q_dot: np.ndarray,
                work: float = 0.0) -> np.ndarray:
        """A new y after :meth:`needs_restart` said so (default: :meth:`initial`)."""
        return self.initial(t, q, q_dot, work)

    def info(self) -> dict:
        """Attributes recorded in the result's `solver` group."""
        return {}


def energy_scale(model, p: np.ndarray, t: float, q: np.ndarray, q_dot: np.ndarray) -> float:
    """S = |E| + 2 T + |dE/dq| |q| at a state (T = q_dot^T M q_dot / 2; 2-norms): the size
    of the energies a run moves between T, V and W, known at its start (a pendulum
    released at rest at V = 0 has E = T = 0, but |dV/dq| |q| is its weight times its
    length). 1 when all three vanish. dE/dq by central differences (once per run)."""
    q = np.asarray(q, dtype=float)
    E = model.energy(t, q, q_dot, p)[0]
    T = E - model.energy(t, q, np.zeros_like(q), p)[0]
    grad = np.empty(len(q))
    for j in range(len(q)):
        h = 1e-6 * max(1.0, abs(q[j]))
        up, down = q.copy(), q.copy()
        up[j] += h
        down[j] -= h
        grad[j] = (model.energy(t, up, q_dot, p)[0] - model.energy(t, down, q_dot, p)[0]) \
            / (2 * h)
    S = abs(E) + 2 * abs(T) + float(np.linalg.norm(grad) * np.linalg.norm(q))
    return S if np.isfinite(S) and S > 0 else 1.0
