"""What a run is asked (command-line overrides of the spec's `simulate` section) and what
it answers; the options a run resolves and the hash of its inputs."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.errors import Problem, SpecError
from cdyn.engine.formulations import FORMULATIONS
from cdyn.engine.formulations.choice import AUTO
from cdyn.engine.integrate.trajectory import FailureCause, WorkLimit
from cdyn.engine.spec.options import BACKEND_NAMES, METHOD_NAMES, SimulateOptions

if TYPE_CHECKING:  # sympy: a warm run parses no spec
    from cdyn.engine.run.checkpoint import Checkpoint
    from cdyn.engine.spec.document import Spec


@dataclass
class RunRequest:
    """Command-line overrides of the spec's `simulate` section (None = keep)."""

    method: str | None = None
    rtol: float | None = None
    atol: float | None = None
    t_end: float | None = None
    formulation: str | None = None
    backend: str | None = None
    #: ``--set`` overrides as given (already applied to the spec; recorded for provenance).
    overrides: dict | None = None




@dataclass
class RunResult:
    """How a run ended and where its result is.

    Attributes
    ----------
    status : {"ok", "failed", "interrupted"}
    message : str
    exit_code : int
    output : Path or None
    summary : dict
        What ``cdyn run --json`` prints (status, metrics, solver, initial data).
    limit : WorkLimit or None
        The budget a failed run used up (``simulate.max_steps`` / ``max_wall_time``).
    cause : FailureCause or None
        Why a failed run failed, when known (a rank loss, a singular mass matrix).
    """

    status: str
    message: str
    exit_code: int
    output: Path | None
    summary: dict = field(default_factory=dict)
    limit: WorkLimit | None = None
    cause: FailureCause | None = None


def resolve_options(spec: Spec, request: RunRequest) -> SimulateOptions:
    """Apply command-line overrides, refusing bad values as bad input (exit 2)."""
    problems = []
    changes = {}
    if request.method is not None:
        if request.method not in METHOD_NAMES:
            problems.append(Problem("--method", f"unknown method '{request.method}'; expected "
                                    f"one of: {', '.join(METHOD_NAMES)}"))
        changes["method"] = request.method
    if request.formulation is not None:
        if request.formulation not in FORMULATIONS and request.formulation != AUTO:
            problems.append(Problem("--formulation", f"unknown formulation "
                                    f"'{request.formulation}'; expected one of: "
                                    f"{', '.join((AUTO, *FORMULATIONS))}"))
        changes["formulation"] = request.formulation
    if request.backend is not None:
        if request.backend not in BACKEND_NAMES:
            problems.append(Problem("--backend", f"unknown backend '{request.backend}'; "
                                    f"expected one of: {', '.join(BACKEND_NAMES)}"))
        changes["backend"] = request.backend
    for key in ("rtol", "atol"):
        value = getattr(request, key)
        if value is not None:
            if not (value > 0 and np.isfinite(value)):
                problems.append(Problem(f"--{key}", f"must be a positive number, got {value:g}"))
            changes[key] = value
    if request.t_end is not None:
        changes["t_end"] = request.t_end
        if not request.t_end > spec.simulate.t_start:
            problems.append(Problem("--t-end", f"must be greater than t_start "
                                    f"({spec.simulate.t_start:g}), got {request.t_end:g}"))
    options = dataclasses.replace(spec.simulate, **changes)
    if options.formulation == "projection" and options.method == "LSODA":
        problems.append(Problem("--method" if request.method else "simulate.method",
                                "the projection formulation corrects the solver's state after "
                                "every step, which LSODA (Fortran state) cannot take; use "
                                "DOP853, RK45, Radau or BDF"))
    if problems:
        raise SpecError(spec.source, problems)
    return options



def input_digest(spec: Spec, options: SimulateOptions,
                 checkpoint: Checkpoint | None = None) -> dict:
    """The hash of everything that determines a run's data.

    The spec text, the parameter values after ``--set`` (as exact hex floats), the resolved
    simulate options (command-line overrides applied), the output options, the checkpoint
    interval (restarts change the data) and cdyn's version form a canonical JSON document;
    its SHA-256 is ``input_sha256``. The version is in because another cdyn may compute
    other values: a checkpoint written by it must not be resumed.
    """
    doc = {
        "spec_text": spec.text,
        "cdyn_version": __version__,
        "parameters": {k: float(v).hex() for k, v in spec.parameter_values.items()},
        "simulate": dataclasses.asdict(options),
        "output": dataclasses.asdict(spec.output),
        "checkpoint_every": checkpoint.every if checkpoint is not None else None,
    }
    text = json.dumps(doc, sort_keys=True, default=str)
    doc.pop("spec_text")  # stored on its own (spec_text attribute)
    return {"input_sha256": hashlib.sha256(text.encode()).hexdigest(),
            "input": json.dumps(doc, sort_keys=True, default=str)}

