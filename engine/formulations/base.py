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

    def __init__(self, dynamics: ConstrainedDynamics, options=None):
        self.dynamics = dynamics
        self.model = dynamics.model
        self.n = dynamics.n
        self.options = options
        #: 1 when y ends with the work W of the energy balance, else 0.
        self.nw = 1 if getattr(self.model, "has_energy", False) else 0

    @abstractmethod
    def initial(self, t0: float, q0: np.ndarray, q_dot0: np.ndarray,
                work: float = 0.0) -> np.ndarray:
        """The integrator's initial state y0 from a consistent (q0, q_dot0), with W =
        ``work`` when the balance is kept (a restart carries its W on)."""

    def work(self, y: np.ndarray) -> float | None:
        """W held by y (None when no balance is kept)."""
        return float(y[-1]) if self.nw else None

    def _with_work(self, parts: list, work: float) -> np.ndarray:
        """np.concatenate(parts), with W appended when the balance is kept."""
        return np.concatenate(parts + [[float(work)]] if self.nw else parts)

    def _work_rate(self, t, q, q_dot, acc) -> list:
        """[dW/dt] when the balance is kept, else [] (to append to dy/dt)."""
        return [self.dynamics.work_rate(t, q, q_dot, acc)] if self.nw else []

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
