"""The integration methods, one :class:`Method` record each: the only list of them.

Everything else that names a method reads :data:`METHODS`: the spec's `simulate.method`
choices (``METHOD_NAMES``), the CLI's help, the Python driver (which scipy class, how a
corrected state re-enters it), the compiled backend (which C entry point, its first
chunk), the work-precision study's computed reference and the tests parametrized over
the registry. Adding a method is one record here (see docs/architecture.md, "How to add
a method"), plus, optionally, one C driver; :func:`register` adds one at run time (a
plugin's method, or a test's), before the rest of cdyn is imported.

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
    reference_rtol : float or None
        The rtol of this method's run in the work-precision study's computed reference
        (the tightest its scipy solver takes: scipy raises an rtol below 100 eps to that
        floor, with a warning); None for a method that is not one of the reference's
        runs. The reference methods (one per family, explicit and implicit, so that their
        agreement means something) are also the study's default methods.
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
    reference_rtol: float | None = None
    #: The C driver keeps a workspace across its chunks of steps (Radau's Jacobian and
    #: factorisations), made by ``cdyn_<method>_new`` and freed by ``cdyn_<method>_free``
    #: and passed in the method's own argument struct.
    c_workspace: bool = False

    @property
    def compiled(self) -> bool:
        """The compiled backend has a C driver for it."""
        return self.c_entry is not None

    @property
    def takes_corrected_state(self) -> bool:
        """A corrected state re-enters the running solver (its step size, order and
        history kept): the projection formulation's correction after every step is
        only worth it then; a method that gets a new solver at every step does not."""
        return self.restart is not Restart.NEW_SOLVER


#: Every method, by name, in the order the docs and the CLI list them.
METHODS: dict[str, Method] = {m.name: m for m in (
    Method("DOP853", implicit=False, order=8, error_order=7,
           dense_output="7th-order interpolant (3 extra evaluations)",
           scipy_class="DOP853", restart=Restart.RESYNC, c_entry="cdyn_dop853",
           first_chunk_steps=1000, stability_radius=6.0, reference_rtol=3e-14,
           summary="explicit Runge-Kutta 8(5,3), the default"),
    Method("RK45", implicit=False, order=5, error_order=4,
           dense_output="4th-order interpolant (free)",
           scipy_class="RK45", restart=Restart.RESYNC, c_entry="cdyn_rk45",
           first_chunk_steps=2000, stability_radius=3.3,
           summary="explicit Runge-Kutta 5(4), Dormand-Prince"),
    Method("Radau", implicit=True, order=5, error_order=3,
           dense_output="the collocation polynomial (cubic)",
           scipy_class="Radau", restart=Restart.RESYNC, c_entry="cdyn_radau5",
           c_workspace=True,
           first_chunk_steps=100, reference_rtol=1e-13,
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
#: `simulate.method`'s default, and what ``auto`` chooses for a problem that is not stiff.
DEFAULT_METHOD = "DOP853"
#: What ``auto`` chooses for a stiff problem.
STIFF_METHOD = "Radau"

# Whether the records were read as a whole (a derived tuple made from them): from then on
# a registered record would be missing from the tuples already made, so register refuses.
_records_read = False


def records() -> tuple[Method, ...]:
    """Every record, in the order of :data:`METHODS`.

    Everything that derives a list from the records reads them here (or through the
    functions below), which closes :func:`register`: a record added after a tuple was
    derived would be missing from it. Lookups of one name (``METHODS[name]``) stay live.
    """
    global _records_read
    _records_read = True
    return tuple(METHODS.values())


def register(method: Method) -> None:
    """Add a method record at run time, after the shipped ones.

    Call it before anything else of cdyn is imported (the spec's choices, the integrate
    layer's tuples and the compiled backend's method table are derived once, at their
    import): e.g. in a module imported first, or a pytest plugin (``-p``). A method with a
    ``scipy_class`` then runs on the Python backend by this record alone; without a
    ``c_entry`` the compiled backend falls back to Python for it, saying why.

    Parameters
    ----------
    method : Method
        The new record; its ``name`` must not be taken.

    Raises
    ------
    ValueError
        The name is already a method (or ``auto``).
    RuntimeError
        The records were already read to derive a list (see :func:`records`).
    """
    if method.name in METHODS or method.name == AUTO:
        raise ValueError(f"method '{method.name}' is already registered")
    if _records_read:
        raise RuntimeError(f"method '{method.name}' registered after the method lists were "
                           "derived from the records: register it before importing the "
                           "rest of cdyn")
    METHODS[method.name] = method


def method_names() -> tuple[str, ...]:
    """`simulate.method`'s accepted values: every method, then ``auto``."""
    return (*(m.name for m in records()), AUTO)


def compiled_methods() -> tuple[str, ...]:
    """The methods with a C driver."""
    return tuple(m.name for m in records() if m.compiled)


def python_methods() -> tuple[str, ...]:
    """The methods with a scipy solver class (the Python backend runs them)."""
    return tuple(m.name for m in records() if m.scipy_class is not None)


def explicit_methods() -> tuple[str, ...]:
    """The explicit methods."""
    return tuple(m.name for m in records() if not m.implicit)


def implicit_methods() -> tuple[str, ...]:
    """The methods that use a Jacobian."""
    return tuple(m.name for m in records() if m.implicit)


def correcting_methods() -> tuple[str, ...]:
    """The methods a corrected state re-enters (:attr:`Method.takes_corrected_state`)."""
    return tuple(m.name for m in records() if m.takes_corrected_state)


def reference_methods() -> dict[str, float]:
    """Name -> rtol of the work-precision reference's runs (:attr:`Method.reference_rtol`)."""
    return {m.name: m.reference_rtol for m in records() if m.reference_rtol is not None}


def stability_radii() -> dict[str, float]:
    """Name -> :attr:`Method.stability_radius` of the methods that have one."""
    return {m.name: m.stability_radius for m in records() if m.stability_radius is not None}


def spoken_list(names) -> str:
    """``"A, B, C or D"``: names as a message lists them."""
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def help_text() -> str:
    """The CLI's ``--method`` help, from the records."""
    return ", ".join(m.name for m in records()) + f" or {AUTO} (" + "; ".join(
        f"{m.name}: {m.summary}" for m in METHODS.values()) + ")."
