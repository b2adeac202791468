"""The two backends a run integrates on, behind one interface, and the choice between them.

:class:`Backend` is what a run asks of a backend: the numeric model it reads, the
evaluator of Eq. (5)'s terms its dynamics are built with, the first-order right-hand side,
and :meth:`Backend.integrate` -> Trajectory. :class:`PythonBackend` runs scipy's solvers on
the lambdified model; :class:`CompiledBackend` runs the C drivers on a compiled library
(and checks their result with Python replays: the C drivers keep the rank calibration of
dependent constraints but do not watch the rank margin of A at accepted states).
How a run ends (a failure, a budget, a signal) is decided once, in the drivers' base class
(:class:`cdyn.engine.integrate.driver.Driver`), for both. :func:`select_backend` makes the
one :class:`BackendDecision` of a run.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from cdyn.engine.compiled.build import build, build_family, build_sensitivities
from cdyn.engine.compiled.constants import Unsupported, applicability
from cdyn.engine.compiled.driver import StreamOverflow, integrate_compiled
from cdyn.engine.compiled.library import CompiledLibrary, load
from cdyn.engine.compiled.library_model import LibraryModel
from cdyn.engine.compiled.sens_library import attach
from cdyn.engine.contract.methods import DEFAULT_METHOD
from cdyn.engine.errors import Problem, SpecError
from cdyn.engine.formulations import Formulation
from cdyn.engine.formulations.sensitivity import WithSensitivities
from cdyn.engine.integrate.audits import RankAudit, audit_rank, diagnose_failure
from cdyn.engine.integrate.driver import integrate_python
from cdyn.engine.integrate.events import EventFunctions
from cdyn.engine.integrate.trajectory import Trajectory
from cdyn.engine.numeric.dynamics import ConstrainedDynamics, RankCalibration
from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.spec.options import SimulateOptions

if TYPE_CHECKING:
    from cdyn.engine.run.stream import SampleStream
    from cdyn.engine.spec.document import Spec

PYTHON, COMPILED = "python", "compiled"
#: Whether the compiled Radau calls back into the Python analytic Jacobian
#: (formulation.jacobian). It does not: column-wise differences in C cost 2n evaluations of
#: microseconds each, a callback ~1.5 ms. Measured on the stiff spring (rtol 1e-6): the 146
#: callbacks were 0.23 s of its 0.24 s integration; with differences in C 0.011 s, the same
#: 216 steps and 146 Jacobians, the same error 4.1e-7 against the reference (rtol 1e-9:
#: 1174 vs 1163 steps, 6.1e-10 vs 6.4e-10).
COMPILED_RADAU_CALLBACK_JACOBIAN = False
#: Why a run with forward sensitivities on a templated family's model runs on Python: its
#: library serves every N and has no sensitivity derivatives. (run.simulate derives a
#: family with sensitivities as expanded, so only a caller's template model meets this.)
SENSITIVITIES_FAMILY_REASON = ("forward sensitivities of a templated family are integrated "
                               "on the Python backend only")
#: Formulations whose sensitivities the C drivers integrate (csrc/uk_sens.c).
COMPILED_SENSITIVITY_FORMULATIONS = ("standard", "baumgarte", "projection")
#: Why a spec with `constraints.unilateral` runs on the Python backend: the compiled
#: backend runs the smooth phases between the transitions in C with the active rows as
#: holonomic rows after the model's own (compiled/contact_codegen.py), which is the
#: Python driver's order of A's rows only without nonholonomic rows; and it integrates
#: no sensitivities. (The formulations that take unilateral rows, standard and
#: projection, both run in C.)
UNILATERAL_REASON = ("the spec has unilateral constraints (impacts, contact, release), "
                     "which the compiled backend runs only beside holonomic constraints "
                     "and without sensitivities")


@dataclass(frozen=True)
class BackendDecision:
    """Which backend a run uses and why.

    Attributes
    ----------
    chosen : {"python", "compiled"}
    requested : {"auto", "python", "compiled"}
        `simulate.backend` (after ``--backend``).
    reason : str
        Why (``requested``, ``cached KEY.so``, ``built KEY.so``, or why the compiled
        backend does not apply).
    library : CompiledLibrary or None
        The loaded library of a compiled run.
    """

    chosen: str
    requested: str
    reason: str
    library: CompiledLibrary | None = None

    @property
    def note(self) -> str:
        """The result's ``backend_note``, e.g. ``python (requested)``."""
        return f"{self.chosen} ({self.reason})"

    def to_python(self, reason: str) -> BackendDecision:
        """The decision to run on Python after all (``reason`` says why)."""
        return BackendDecision(PYTHON, self.requested, reason)


def select_backend(spec: Spec, model: NumericModel, options: SimulateOptions
                   ) -> BackendDecision:
    """`simulate.backend` resolved for this run.

    ``auto`` uses the compiled backend where it applies and a C compiler is present, else
    the Python one (the reason says why); ``compiled`` refuses (SpecError, exit 2) when it
    cannot run.
    """
    if options.backend == PYTHON:
        return BackendDecision(PYTHON, options.backend, "requested")
    method = options.method
    reason = UNILATERAL_REASON if spec.unilateral and (
        options.sensitivities or spec.nonholonomic) else \
        applicability(options.formulation, DEFAULT_METHOD if method == "auto" else method)
    if reason is None and options.sensitivities:
        reason = sensitivity_reason(model, options)
    if reason is None:
        try:
            key = getattr(model, "library_key", None)  # a warm model knows its library
            library = load(model, key, False) if key and not options.sensitivities \
                else None
            if options.sensitivities:  # the model's library with their derivatives
                library = build_sensitivities(model)
            elif library is None:
                # a templated family's library serves every N (its key has no N in it)
                library = build_family(model) if hasattr(model, "template") else \
                    build(model)
            how = "cached" if library.cache_hit else "built"
            family = "" if library.family_size is None else \
                f"; one library for every N of the family, run at N = {library.family_size}"
            return BackendDecision(COMPILED, options.backend,
                                   f"{how} {library.path.name}{family}", library)
        except Unsupported as exc:
            reason = str(exc)
    if options.backend == COMPILED:
        raise SpecError(spec.source, [Problem("simulate.backend", f"the compiled backend "
                                              f"cannot run this: {reason}",
                                              spec.lines.get("simulate.backend",
                                                             spec.lines.get("simulate")))])
    return BackendDecision(PYTHON, options.backend, reason)


def sensitivity_reason(model: NumericModel, options: SimulateOptions) -> str | None:
    """Why the C drivers cannot integrate this run's forward sensitivities (None: they
    can; a dependent constraint set is found only at the start, CompiledBackend.unsupported)."""
    if hasattr(model, "template"):
        return SENSITIVITIES_FAMILY_REASON
    if options.formulation not in COMPILED_SENSITIVITY_FORMULATIONS:
        return (f"the compiled backend integrates forward sensitivities with the "
                f"formulations {', '.join(COMPILED_SENSITIVITY_FORMULATIONS)}")
    return None


def make_backend(decision: BackendDecision, model: NumericModel,
                 options: SimulateOptions) -> Backend:
    """The backend of ``decision`` for ``model`` (the lambdified or warm model)."""
    if decision.chosen == COMPILED:
        return CompiledBackend(decision, model, options)
    return PythonBackend(decision, model, options)


class Backend(ABC):
    """What a run asks of a backend (see the module docstring).

    Parameters
    ----------
    decision : BackendDecision
    base : NumericModel
        The run's model (lambdified, or warm from a manifest).
    options : SimulateOptions
    """

    name: ClassVar[str]

    def __init__(self, decision: BackendDecision, base: NumericModel,
                 options: SimulateOptions):
        self.decision, self.base, self.options = decision, base, options
        #: The numeric model the run reads (initial data, formulations, post-processing).
        self.model: NumericModel = base

    def dynamics(self) -> ConstrainedDynamics:
        """Eq. (5) on this backend's model, with its evaluator of the terms."""
        return ConstrainedDynamics(self.model, self.model.p, terms=self.terms(),
                                   constraint_nonzeros=self.constraint_nonzeros())

    def atol(self, formulation: Formulation, ny: int) -> float | np.ndarray:
        """The absolute tolerance of the integration: ``options.atol``, or with
        `simulate.atol` given per coordinate one value per state entry (ny): each named
        coordinate's for it and its velocity, ``options.atol`` for the others and for the
        work W; constraint-velocity's independent velocities (its partition changes
        during a run) take the smallest of all coordinates' values."""
        o = self.options
        if not o.atol_coordinates:
            return o.atol
        names = list(self.model.coordinates)
        n = len(names)
        per = np.full(n, o.atol)
        for name, value in o.atol_coordinates:
            per[names.index(name)] = value
        out = np.full(ny, o.atol)
        out[:n] = per
        if formulation.name == "constraint-velocity":
            out[n:n + n - len(formulation.dependent)] = per.min()
        else:
            out[n:2 * n] = per
        return out

    @abstractmethod
    def terms(self) -> Callable | None:
        """``(t, q, q_dot, p) -> (M, Q, A, b)``, or None for the model's own."""

    def constraint_nonzeros(self) -> Callable | None:
        """``(t, q, q_dot, p) -> (rows, columns, values)`` of A's structural nonzeros
        (:class:`~cdyn.engine.numeric.dynamics.ConstrainedDynamics`), None without."""
        return None

    @abstractmethod
    def rhs(self, formulation: Formulation) -> Callable[[float, np.ndarray], np.ndarray]:
        """The first-order right-hand side f(t, y) the integration evaluates."""

    @abstractmethod
    def prepare(self) -> None:
        """Generate now what the run's evaluations need (setup time, not integration)."""

    def unsupported(self, method: str, calibration: RankCalibration) -> str | None:
        """Why this backend cannot run ``method`` from this start (None: it can)."""
        return None

    def integrate(self, formulation: Formulation, method: str, t0: float, y0: np.ndarray,
                  t1: float, times: np.ndarray, *, max_steps: int, max_wall_time: float,
                  progress: Callable[[float], None] | None = None,
                  stream: SampleStream | None = None,
                  events: EventFunctions | None = None) -> Trajectory:
        """Integrate from (t0, y0) to t1, sampled at ``times`` (into ``stream`` when given),
        locating ``events`` when given (on the compiled backend the library evaluates
        them in C: its model was generated with the spec's events).

        Never raises for numerical trouble, a used-up budget or a signal: the
        Trajectory's status and message say how the run ended."""
        traj = self._drive(formulation, method, t0, y0, t1, times, max_steps=max_steps,
                           max_wall_time=max_wall_time, progress=progress, stream=stream,
                           events=events)
        self._check(formulation, method, traj, max_wall_time)
        return traj

    @abstractmethod
    def _drive(self, formulation, method, t0, y0, t1, times, *, max_steps, max_wall_time,
               progress, stream, events=None) -> Trajectory:
        """One call of this backend's driver."""

    @abstractmethod
    def _check(self, formulation, method, traj: Trajectory, max_wall_time: float) -> None:
        """Checks of a finished integration (they may change its status and message)."""

    def residuals(self) -> Callable | None:
        """``(t, q, q_dot, p) -> (phi, [phi_dot; psi], invariants)`` at all samples at once,
        or None (the post-processing evaluates them one by one)."""
        return None

    def stiffness_functions(self, formulation: Formulation) -> tuple[Callable | None,
                                                                     Callable | None]:
        """(rhs, fd_jacobian) the stiffness check differentiates (None, None: the
        formulation's own)."""
        return None, None

    def info(self) -> dict:
        """The result's backend fields (``backend_drivers``: where a compiled run's drivers
        library came from, ``installed``, ``cached`` or ``built`` by this process;
        ``rank_audit``: what the after-the-fact rank audit of a compiled run did;
        ``audit_replays``: how many sample intervals it replayed in Python)."""
        # Both backends write the same fields: the Python driver needs no after-the-fact
        # audit, since it tests the rank of A at every accepted state itself.
        audit = RankAudit(False, "the Python driver tests the rank of A at every step")
        return {"backend": self.name, "backend_note": self.decision.note,
                "backend_cache": "not used", "backend_build_s": 0.0,
                "backend_drivers": "not used",
                "rank_audit": audit.to_dict(), "audit_replays": 0}

    @property
    def library_key(self) -> str | None:
        """The cache key of the compiled library run on (None on Python)."""
        return None


class PythonBackend(Backend):
    """scipy's solvers on the lambdified model (every method and formulation)."""

    name = PYTHON

    def terms(self) -> Callable | None:
        return None

    def rhs(self, formulation):
        return formulation.rhs

    def prepare(self) -> None:
        self.model.dynamics  # noqa: B018  (generate the code now, so setup time is honest)

    def _drive(self, formulation, method, t0, y0, t1, times, *, max_steps, max_wall_time,
               progress, stream, events=None) -> Trajectory:
        return integrate_python(formulation, method, t0, y0, t1, times,
                                rtol=self.options.rtol, atol=self.atol(formulation, len(y0)),
                                max_steps=max_steps, max_wall_time=max_wall_time,
                                progress=progress,
                                sink=stream.append if stream is not None else None,
                                events=events)

    def _check(self, formulation, method, traj: Trajectory, max_wall_time: float) -> None:
        pass  # the Python driver watches the rank of A itself


class CompiledBackend(Backend):
    """The C drivers on a compiled library; the run's model is the library's
    :class:`~cdyn.engine.compiled.library_model.LibraryModel`."""

    name = COMPILED

    def __init__(self, decision: BackendDecision, base: NumericModel,
                 options: SimulateOptions):
        super().__init__(decision, base, options)
        self.library = decision.library
        self.model = LibraryModel(base, self.library)
        #: What the rank audits of the run's integrations did (None before one).
        self.rank_audit: RankAudit | None = None
        #: The libraries of the unilateral rows' active sets met so far (contact runs).
        self.active_sets: dict[tuple, CompiledLibrary] = {}

    def terms(self) -> Callable:
        return self.library.terms

    def constraint_nonzeros(self) -> Callable | None:
        return self.library.constraint_nonzeros

    def prepare(self) -> None:
        pass  # the library is loaded

    def rhs(self, formulation):
        o = self.options
        return self.library.rhs_function(self.model.p, o.formulation, o.baumgarte_alpha,
                                         o.baumgarte_beta, formulation=formulation,
                                         calibration=formulation.dynamics.calibration)

    def unsupported(self, method: str, calibration: RankCalibration) -> str | None:
        if self.options.method == "auto":  # `auto` resolved to a method only now
            reason = applicability(self.options.formulation, method)
            if reason:
                return reason
        if calibration.kind == "singular" or (calibration.kind == "redundant"
                                              and calibration.rank == 0):
            # Dependent constraints run in C at the calibrated rank (csrc/uk_rank.c); a
            # start with no solution fails at t0 with the Python driver's diagnosis, and
            # a consistent start with A = 0 has no rank to keep.
            return (f"rank A = {calibration.rank} < m = {self.model.m} at the start"
                    + (" and A q_ddot = b has no solution there: the Python backend "
                       "diagnoses the singular start" if calibration.kind == "singular"
                       else " = 0: the Python backend solves it"))
        if self.options.sensitivities and calibration.kind == "redundant":
            # uk_sens.c solves the KKT system by LU, singular with dependent rows (the
            # Python backend's least squares serve there)
            return (f"rank A = {calibration.rank} < m = {self.model.m} at the start: "
                    "forward sensitivities with dependent constraints run on the Python "
                    "backend")
        return None

    def _drive(self, formulation, method, t0, y0, t1, times, *, max_steps, max_wall_time,
               progress, stream, events=None) -> Trajectory:
        o = self.options
        if events is not None and events.unilateral is not None:
            traj = self._drive_contacts(formulation, method, t0, y0, t1, times,
                                        max_steps=max_steps, max_wall_time=max_wall_time,
                                        progress=progress, stream=stream, events=events)
            formulation.dynamics.n_evaluations += traj.nfev
            return traj
        # a run with sensitivities: the library's descriptor with them attached (C
        # integrates S beside the state, csrc/uk_sens.c)
        library = attach(self.library, formulation.terms.P, formulation.sigma) \
            if isinstance(formulation, WithSensitivities) else self.library

        def run(sink_block):
            return integrate_compiled(
                library, formulation, method, t0, y0, t1, times, rtol=o.rtol,
                atol=self.atol(formulation, len(y0)), max_steps=max_steps,
                max_wall_time=max_wall_time,
                alpha=o.baumgarte_alpha, beta=o.baumgarte_beta, progress=progress,
                jacobian=formulation.jacobian if formulation.has_jacobian
                and COMPILED_RADAU_CALLBACK_JACOBIAN else None,
                sink_block=sink_block, events=events)

        if stream is None:
            traj = run(None)
        else:
            try:  # samples straight to disk: flat memory
                traj = run(stream.extend)
            except StreamOverflow:
                # One step covered more sample times than the window holds: run again in
                # memory (the step sequence is the same), into a new spool.
                stream.restart()
                traj = run(None)
        formulation.dynamics.n_evaluations += traj.nfev
        return traj

    def _drive_contacts(self, formulation, method, t0, y0, t1, times, *, max_steps,
                        max_wall_time, progress, stream, events) -> Trajectory:
        """Unilateral rows: C's smooth phases, Python's transitions
        (:mod:`cdyn.engine.compiled.contact_driver`), each active set on its library."""
        from cdyn.engine.compiled.contact_codegen import build_active_set
        from cdyn.engine.compiled.contact_driver import ContactRun

        o = self.options

        def library_for(active):
            if active not in self.active_sets:
                self.active_sets[active] = build_active_set(self.base, active)
            return self.active_sets[active]

        traj = ContactRun(library_for, formulation, method, t0, y0, t1, times,
                          events=events, rtol=o.rtol, atol=self.atol(formulation, len(y0)),
                          max_steps=max_steps, max_wall_time=max_wall_time,
                          alpha=o.baumgarte_alpha, beta=o.baumgarte_beta,
                          progress=progress).run()
        if stream is not None and len(traj.t):  # the samples to disk as the others'
            stream.extend(np.asarray(traj.t, dtype=float), traj.q, traj.q_dot,
                          np.asarray(traj.work) if len(traj.work) else None)
            traj.t, traj.q, traj.q_dot, traj.work = [], [], [], []
        return traj

    def _check(self, formulation, method, traj: Trajectory, max_wall_time: float) -> None:
        if getattr(formulation.dynamics, "contacts", None) is not None:
            # the active set changes A along the run: a replay on one set of rows would
            # not be this run's (the Python driver does not audit contact runs either)
            audit = RankAudit(False, "unilateral rows: the active set changes A")
            self.rank_audit = audit if self.rank_audit is None else \
                self.rank_audit.followed_by(audit)
            return
        # The C driver does not watch the rank of A: a Python replay of the last stretch
        # names a rank loss as the cause of a failure, and a successful run is audited
        # for a rank loss it stepped across.
        o = self.options
        diagnose_failure(formulation, traj, rtol=o.rtol, atol=o.atol, method=method,
                         max_wall_time=max_wall_time)
        audit = audit_rank(formulation, traj, rtol=o.rtol, atol=o.atol, method=method)
        self.rank_audit = audit if self.rank_audit is None else \
            self.rank_audit.followed_by(audit)

    def residuals(self) -> Callable:
        return self.library.residuals

    def stiffness_functions(self, formulation: Formulation):
        if isinstance(formulation, WithSensitivities):
            return None, None  # the formulation's own (its state carries S)
        o, library, p = self.options, self.library, self.model.p

        def fd_jacobian(t, y):
            return library.jacobian(t, y, p, analytic=False, name=o.formulation,
                                    alpha=o.baumgarte_alpha, beta=o.baumgarte_beta,
                                    work_scale=formulation.work_scale,
                                    calibration=formulation.dynamics.calibration)

        return self.rhs(formulation), fd_jacobian

    def info(self) -> dict:
        audit = self.rank_audit.to_dict() if self.rank_audit is not None else None
        return {**super().info(), "backend_cache": "hit" if self.library.cache_hit else "miss",
                "backend_build_s": self.library.build_s,
                "backend_drivers": self.library.drivers.origin, "rank_audit": audit,
                "audit_replays": len(self.rank_audit.replayed) if self.rank_audit else 0}

    @property
    def library_key(self) -> str:
        return self.library.key
