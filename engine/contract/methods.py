"""The integration methods, one :class:`Method` record each: the only list of them.

Everything else that names a method reads :data:`METHODS`: the spec's `simulate.method`
choices (``METHOD_NAMES``), the CLI's help, the Python driver (which scipy class, how a
corrected state re-enters it), the compiled backend (which C entry point, its first
chunk) and the tests parametrized over the registry. Adding a method is one record here
(see docs/architecture.md, "How to add a method"), plus, optionally, one C driver.

Standard library only: ``setup.py`` and the header generator load this file by path.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Restart(StrEnum):
    """How a state corrected after an accepted step (the projection formulation moves it
    onto the constraint manifold) re-enters a running solver."""

    #: The solver's own ``reset_state`` hook (cdyn's subclass of the scipy class): state
    #: and derivative replaced, the step size (and Radau's factorisation) kept.
    RESYNC = "resync"
    #: BDF: as RESYNC, and the first backward difference is the state (the order and the
    #: higher differences are kept).
    RESYNC_DIFFERENCES = "resync-differences"
    #: A new solver object at the corrected state with the last step size (LSODA keeps
    #: its state inside Fortran: nothing else can reach it).
    NEW_SOLVER = "new-solver"


@dataclass(frozen=True)
class Method:
    """One integration method of `simulate.method`.

    Attributes
    ----------
    name : str
        The spec's and the CLI's name (scipy's spelling).
    implicit : bool
        Uses a Jacobian (stiff problems); explicit methods are bounded by their
        stability region.
    order : int
        Order of the propagated solution (the highest, for variable-order methods).
    error_order : int
        Order of the error estimate that controls the step (scipy's
        ``error_estimator_order``; the step-size exponent is ``-1 / (error_order + 1)``).
    dense_output : str
        What interpolates between steps (the samples come from it).
    scipy_class : str or None
        The ``scipy.integrate`` class of the Python backend (None: compiled only).
    restart : Restart
        How a corrected state re-enters the Python solver.
    c_entry : str or None
        The exported function of the drivers library (``csrc/``) that runs this method,
        None for a method on the Python backend only.
    first_chunk_steps : int or None
        Steps of the compiled driver's first chunk (later chunks are sized by time); only
        with ``c_entry``.
    stability_radius : float or None
        Explicit methods: the extent of the stability region along the negative real axis
        in h*lambda (the stiffness audit's bound); None for implicit ones.
    summary : str
        One line for the CLI's help and the docs.
    """

    name: str
    implicit: bool
    order: int
    error_order: int
    dense_output: str
    scipy_class: str | None
    restart: Restart
    c_entry: str | None = None
    first_chunk_steps: int | None = None
    stability_radius: float | None = None
    summary: str = ""

    @property
    def compiled(self) -> bool:
        """The compiled backend has a C driver for it."""
        return self.c_entry is not None


#: Every method, by name, in the order the docs and the CLI list them.
METHODS: dict[str, Method] = {m.name: m for m in (
    Method("DOP853", implicit=False, order=8, error_order=7,
           dense_output="7th-order interpolant (3 extra evaluations)",
           scipy_class="DOP853", restart=Restart.RESYNC, c_entry="cdyn_dop853",
           first_chunk_steps=1000, stability_radius=6.0,
           summary="explicit Runge-Kutta 8(5,3), the default"),
    Method("RK45", implicit=False, order=5, error_order=4,
           dense_output="4th-order interpolant (free)",
           scipy_class="RK45", restart=Restart.RESYNC, c_entry="cdyn_rk45",
           first_chunk_steps=2000, stability_radius=3.3,
           summary="explicit Runge-Kutta 5(4), Dormand-Prince"),
    Method("Radau", implicit=True, order=5, error_order=3,
           dense_output="the collocation polynomial (cubic)",
           scipy_class="Radau", restart=Restart.RESYNC, c_entry="cdyn_radau5",
           first_chunk_steps=100,
           summary="implicit Radau IIA of order 5, for stiff systems"),
    Method("BDF", implicit=True, order=5, error_order=5,
           dense_output="the backward-difference polynomial",
           scipy_class="BDF", restart=Restart.RESYNC_DIFFERENCES,
           summary="implicit variable-order BDF (1-5), Python backend"),
    Method("LSODA", implicit=True, order=12, error_order=12,
           dense_output="the Nordsieck history",
           scipy_class="LSODA", restart=Restart.NEW_SOLVER,
           summary="Adams/BDF switching (ODEPACK), Python backend"),
)}
#: The choice that picks a method from the problem (integrate.methods.choose_method).
AUTO = "auto"


def method_names() -> tuple[str, ...]:
    """`simulate.method`'s accepted values: every method, then ``auto``."""
    return (*METHODS, AUTO)


def compiled_methods() -> tuple[str, ...]:
    """The methods with a C driver."""
    return tuple(name for name, m in METHODS.items() if m.compiled)


def explicit_methods() -> tuple[str, ...]:
    """The explicit methods."""
    return tuple(name for name, m in METHODS.items() if not m.implicit)


def implicit_methods() -> tuple[str, ...]:
    """The methods that use a Jacobian."""
    return tuple(name for name, m in METHODS.items() if m.implicit)


def help_text() -> str:
    """The CLI's ``--method`` help, from the records."""
    return ", ".join(METHODS) + f" or {AUTO} (" + "; ".join(
        f"{m.name}: {m.summary}" for m in METHODS.values()) + ")."
