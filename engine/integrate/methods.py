"""The integration methods: cdyn's solver classes by name, and ``method: auto``.

scipy.integrate is imported when a Python-backend run starts (0.16 s that a compiled run
does not pay).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdyn.engine.contract.methods import (
    DEFAULT_METHOD,
    STIFF_METHOD,
    explicit_methods,
    implicit_methods,
    python_methods,
)
from cdyn.engine.contract.methods import METHODS as METHOD_RECORDS

#: `simulate.method` names of the methods with a scipy solver class ("auto" is resolved
#: by :func:`choose_method`); the records of cdyn.engine.contract.methods say which also
#: have a C port (the compiled backend runs those).
METHODS = python_methods()
#: Explicit methods.
EXPLICIT = explicit_methods()
#: Methods that use a Jacobian.
IMPLICIT = implicit_methods()
#: `auto` picks an implicit method when stiffness ratio * horizon exceeds this.
STIFFNESS_THRESHOLD = 1e4
#: ... and the eigenvalue spread max|lambda| / min nonzero |lambda| exceeds this (fast
#: modes that must be resolved for stability only).
STIFFNESS_SPREAD = 1e3
#: Relative finite-difference step of the Jacobians computed here.
FD_RELATIVE_STEP = 1e-7


def solver_class(method: str) -> type:
    """cdyn's solver class of a `simulate.method` name: the subclass of the record's
    scipy class with the ``reset_state`` hook of its ``restart`` kind
    (:func:`cdyn.engine.integrate.solvers.cdyn_solver`)."""
    if method not in METHODS:
        raise KeyError(method)
    from cdyn.engine.integrate.solvers import cdyn_solver  # imports scipy.integrate

    record = METHOD_RECORDS[method]
    return cdyn_solver(record.scipy_class, record.restart)


def fd_jacobian(rhs: Callable, t: float, y: np.ndarray) -> np.ndarray:
    """d rhs/d y (len(y), len(y)) by forward differences, column by column."""
    f0 = np.asarray(rhs(t, y), dtype=float)
    J = np.empty((len(y), len(y)))
    for j in range(len(y)):
        h = FD_RELATIVE_STEP * max(1.0, abs(y[j]))
        yj = y.copy()
        yj[j] += h
        J[:, j] = (np.asarray(rhs(t, yj), dtype=float) - f0) / h
    return J


def choose_method(rhs: Callable, t0: float, y0: np.ndarray, t1: float) -> tuple[str, str]:
    """Resolve ``method: auto``: STIFF_METHOD (Radau) when the problem looks stiff at the
    start, else DEFAULT_METHOD (DOP853).

    The decision uses the eigenvalues of a finite-difference Jacobian of the first-order
    right-hand side at (t0, y0): stiff when max|lambda| * (t1 - t0) > STIFFNESS_THRESHOLD
    and the spread exceeds STIFFNESS_SPREAD. |lambda|, not |Re lambda|: an explicit
    method's stability region bounds h|lambda| on the imaginary axis too, so an undamped
    stiff spring makes DOP853 stiff-bound just as a damped one does.

    Returns
    -------
    (method, note)
    """
    J = fd_jacobian(rhs, t0, y0)
    if not np.all(np.isfinite(J)):
        return DEFAULT_METHOD, f"auto: Jacobian not finite at the start; using {DEFAULT_METHOD}"
    mags = np.abs(np.linalg.eigvals(J))
    fast = float(mags.max(initial=0.0))
    nonzero = mags[mags > 1e-8 * max(1.0, mags.max(initial=0.0))]
    spread = float(mags.max() / nonzero.min()) if len(nonzero) else 1.0
    measure = fast * (t1 - t0)
    if measure > STIFFNESS_THRESHOLD and spread > STIFFNESS_SPREAD:
        return STIFF_METHOD, (f"auto: stiff (max|lambda| = {fast:.3g}, horizon x rate = "
                              f"{measure:.3g}, eigenvalue spread {spread:.3g}); using "
                              f"{STIFF_METHOD}")
    return DEFAULT_METHOD, (f"auto: not stiff (max|lambda| = {fast:.3g}, horizon x rate = "
                            f"{measure:.3g}, eigenvalue spread {spread:.3g}); using "
                            f"{DEFAULT_METHOD}")
