"""Run and output options of a spec, and the names the spec language accepts for them.

Kept apart from :mod:`cdyn.engine.spec.document` (which parses expressions with sympy) so that the
run engine and a warm run (:mod:`cdyn.engine.run.warm`) use them without importing sympy.
"""

from __future__ import annotations

from dataclasses import dataclass

from cdyn.engine.contract.methods import DEFAULT_METHOD
from cdyn.engine.contract.run_options import RUN_OPTIONS

#: Integration methods accepted by `simulate.method`: the records of
#: cdyn.engine.contract.methods, then ``auto`` (the run option record's choices).
METHOD_NAMES = RUN_OPTIONS["method"].choices
#: Formulations accepted by `simulate.formulation` (the records of
#: cdyn.engine.contract.formulations); ``auto`` (the default) is `projection` for a
#: constrained system, else `standard` (cdyn.engine.formulations.choice).
FORMULATION_NAMES = RUN_OPTIONS["formulation"].choices
#: Backends accepted by `simulate.backend` (:mod:`cdyn.engine.compiled.constants` says when
#: `compiled` applies).
BACKEND_NAMES = RUN_OPTIONS["backend"].choices
#: Largest n for which implicit methods get the analytic Jacobian of Eq. (5) (above it,
#: finite differences: the derivatives of M and A grow as n^3 entries).
ANALYTIC_JACOBIAN_MAX_N = 8
#: Output samples when `output` gives none of samples, every, times.
DEFAULT_SAMPLES = 1001
#: Extra datasets `output.include` may ask for.
OUTPUT_EXTRAS = ("q_ddot", "constraint_force", "multipliers", "q_recovered")


@dataclass(frozen=True)
class SimulateOptions:
    """`simulate:` of a spec. The run option records with a spec key
    (:mod:`cdyn.engine.contract.run_options`) override these fields by name (see
    :func:`cdyn.engine.run.request.resolve_options`)."""

    t_start: float = 0.0
    t_end: float = 10.0
    method: str = DEFAULT_METHOD
    rtol: float = 1e-10
    atol: float = 1e-12
    #: `simulate.atol` given per coordinate ({default: ..., x1: ...}): (name, atol) of the
    #: coordinates named, in the spec's order; each applies to the coordinate and its
    #: velocity, the others take ``atol`` (the mapping's ``default``).
    atol_coordinates: tuple[tuple[str, float], ...] = ()
    formulation: str = "auto"
    baumgarte_alpha: float = 1.0
    baumgarte_beta: float = 1.0
    max_steps: int = 10_000_000
    max_wall_time: float = 3600.0
    backend: str = "auto"
    #: Names whose forward sensitivities are integrated (parameters, ``q0.X``,
    #: ``q_dot0.X``); empty: none (cdyn.engine.run.sensitivity).
    sensitivities: tuple[str, ...] = ()
    #: Whether the sensitivities are in the integrator's error control.
    sensitivity_error_control: bool = True


@dataclass(frozen=True)
class OutputOptions:
    """`output:` of a spec: sample times and extra datasets."""

    samples: int | None = DEFAULT_SAMPLES
    every: float | None = None
    times: tuple[float, ...] | None = None
    include: tuple[str, ...] = ()
