"""cdyn's own subclasses of scipy's solvers: the one declared way a corrected state
re-enters a running solver.

The projection formulation moves every accepted step's end onto the constraint manifold;
the solver must then continue from the corrected state with what it learnt kept (the
step size it proposed for the next step, BDF's order and backward differences, Radau's
Jacobian and LU factorisation). scipy has no public call for that, and its solvers keep
their state in attributes no release promises to keep; so the writes into that state
live here, in one hook per kind of state, and nowhere else:

- :class:`StateReset` (:attr:`Restart.RESYNC`): the explicit Runge-Kutta methods
  (DOP853, RK45, RK23: ``y`` and the first-same-as-last stage ``f``) and Radau (``y`` and
  the derivative ``f`` its Newton iteration and Jacobian start from);
- :class:`DifferencesReset` (:attr:`Restart.RESYNC_DIFFERENCES`): BDF (``y`` and the
  first backward difference ``D[0]``, which is the state);
- :class:`NewSolver` (:attr:`Restart.NEW_SOLVER`): LSODA, whose state lives inside
  Fortran; the driver makes a new solver object at the corrected state instead.

:func:`cdyn_solver` makes (once per scipy class) the subclass of a scipy class with the
hook its method record's ``restart`` kind names: ``class DOP853(StateReset,
scipy.integrate.DOP853)`` and so on, so that a new record naming another scipy class
(RK23) needs no code here. Each hook checks at construction that the attributes it writes
exist on the instance: a scipy release that renames them, or a record whose restart kind
does not fit its class, fails when the solver is made, never with a silently stale state.

Imported only when a Python-backend run starts (scipy.integrate costs 0.16 s to import).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import scipy.integrate

from cdyn.engine.contract.methods import Restart


class _StateHook:
    """Checks at construction that the solver has the instance attributes its hook
    writes (``STATE``)."""

    #: The instance attributes of scipy's solver that :meth:`reset_state` writes.
    STATE: tuple[str, ...] = ()

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # vars(): instance attributes only. DOP853 has a class attribute D (its dense
        # output's coefficients) that a write meant for BDF's differences would corrupt.
        missing = [name for name in self.STATE if name not in vars(self)]
        if missing:
            raise TypeError(f"{type(self).__name__}: scipy's solver has no "
                            f"{', '.join(missing)} for {type(self).RESTART} to reset "
                            "(a scipy release that renamed it, or a method record whose "
                            "restart kind does not fit its scipy class)")

    def _check_time(self, t: float) -> None:
        if t != self.t:
            raise ValueError(f"a state reset at t={t:.17g} of a solver at t={self.t:.17g} "
                             "(only the state at the solver's own time can be corrected)")


class StateReset(_StateHook):
    """Hook of :attr:`Restart.RESYNC`: the state and its derivative are replaced.

    For scipy's explicit Runge-Kutta methods (``f`` is the first-same-as-last stage the
    next step starts from) and Radau (``f`` is the derivative at ``y`` that its Newton
    iteration and a fresh Jacobian start from).
    """

    RESTART = Restart.RESYNC
    STATE = ("y", "f")

    def reset_state(self, t: float, y: np.ndarray, rhs: Callable) -> None:
        """Continue from the corrected state ``y`` at the solver's time ``t``.

        Replaces the state and the derivative at it; keeps everything else: the step
        size proposed for the next step (``h_abs``), the step-size controller's memory,
        and Radau's Jacobian, its LU factorisation and the collocation polynomial that
        predicts the next step's Newton start. Those belong to the uncorrected state, a
        distance of the correction (the constraint tolerance) away.

        Parameters
        ----------
        t : float
            The solver's time (``self.t``): only the state of the last accepted step is
            corrected.
        y : ndarray (n,)
            The corrected state.
        rhs : callable
            ``rhs(t, y) -> (n,)``, the right-hand side, evaluated once at ``(t, y)``. It is
            the formulation's own function, not the solver's wrapper, so the evaluation
            is not counted in ``nfev`` (the count of the solver's own work).

        Raises
        ------
        ValueError
            ``t`` is not the solver's time.
        """
        self._check_time(t)
        self.y = y
        self.f = rhs(t, y)


class DifferencesReset(_StateHook):
    """Hook of :attr:`Restart.RESYNC_DIFFERENCES`: scipy's BDF, which keeps the state as
    the first row of its backward differences ``D``."""

    RESTART = Restart.RESYNC_DIFFERENCES
    STATE = ("y", "D")

    def reset_state(self, t: float, y: np.ndarray, rhs: Callable) -> None:
        """Continue from the corrected state ``y`` at the solver's time ``t``.

        Replaces the state and the first backward difference (the state itself); keeps
        the order, the higher differences, the step size, the Jacobian and its LU
        factorisation. BDF keeps no derivative at its state, so ``rhs`` is not evaluated.

        Parameters
        ----------
        t : float
            The solver's time (``self.t``).
        y : ndarray (n,)
            The corrected state.
        rhs : callable
            ``rhs(t, y) -> (n,)``; unused (the same call as :meth:`StateReset.reset_state`).

        Raises
        ------
        ValueError
            ``t`` is not the solver's time.
        """
        self._check_time(t)
        self.D[0] = y
        self.y = y


class NewSolver:
    """Marker of :attr:`Restart.NEW_SOLVER`: no hook. The solver's state is out of reach
    (LSODA's lives inside Fortran), so a corrected state gets a new solver object at it,
    started with the last step size (the driver's ``_restart``)."""

    RESTART = Restart.NEW_SOLVER


#: The hook class of each restart kind.
HOOKS: dict[Restart, type] = {hook.RESTART: hook
                              for hook in (StateReset, DifferencesReset, NewSolver)}


@functools.cache
def cdyn_solver(scipy_class: str, restart: Restart) -> type:
    """cdyn's subclass of ``scipy.integrate.<scipy_class>`` with the hook of ``restart``.

    Parameters
    ----------
    scipy_class : str
        A ``scipy.integrate`` OdeSolver class name (a method record's ``scipy_class``).
    restart : Restart
        The record's ``restart`` kind.

    Returns
    -------
    type
        ``class <scipy_class>(<hook>, scipy.integrate.<scipy_class>)``, made once per
        pair; it constructs as scipy's class does.
    """
    base = getattr(scipy.integrate, scipy_class)
    hook = HOOKS[restart]
    return type(scipy_class, (hook, base), {
        "__module__": __name__,
        "__doc__": f"scipy's {scipy_class} with the {hook.__name__} hook ({restart}).",
    })
