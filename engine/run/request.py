"""What a run is asked (command-line overrides of the spec's `simulate` section) and what
it answers; the one check of run options, the options a run resolves and the hash of its
inputs."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from cdyn.engine import __version__
from cdyn.engine.contract.methods import METHODS as METHOD_RECORDS
from cdyn.engine.contract.methods import correcting_methods, spoken_list
from cdyn.engine.contract.run_options import RUN_OPTIONS, RunOption, request_options
from cdyn.engine.errors import Problem, SpecError, UsageError
from cdyn.engine.integrate.trajectory import FailureCause, WorkLimit
from cdyn.engine.spec.float_values import float_values
from cdyn.engine.spec.options import SimulateOptions

if TYPE_CHECKING:  # sympy: a warm run parses no spec
    from cdyn.engine.run.checkpoint import Checkpoint
    from cdyn.engine.spec.document import Spec


class OptionError(UsageError):
    """Bad values of run options (exit code 2), each named as its user wrote it.

    ``str(error)`` names the API's keyword (``rtol: must be a positive number, got -1``);
    :meth:`lines`, what the command line prints, names the flag (``error: --rtol: ...``).
    The message after the name is the same for both.
    """

    def __init__(self, problems: list[tuple[RunOption, str]]):
        self.problems = list(problems)
        super().__init__("\n".join(f"{option.name}: {message}"
                                    for option, message in self.problems))

    def lines(self) -> list[str]:
        return [f"error: {option.flag}: {message}" for option, message in self.problems]


def check_run_options(values: Mapping[str, object]) -> dict[str, object]:
    """The one check of run options (:data:`~cdyn.engine.contract.run_options.RUN_OPTIONS`):
    each value on its own, against its record.

    Parameters
    ----------
    values : mapping of str to object
        Option name -> value (None: not given).

    Returns
    -------
    dict
        The same options, normalized (a float option's int as a float).

    Raises
    ------
    OptionError
        Every bad value, each named by its keyword (``str``) and its flag (``lines``).
    TypeError
        A name that is no run option (as Python says of an unknown keyword).
    """
    unknown = [name for name in values if name not in RUN_OPTIONS]
    if unknown:
        raise TypeError(f"unexpected run option '{unknown[0]}'; expected one of: "
                        f"{', '.join(RUN_OPTIONS)}")
    problems = [(RUN_OPTIONS[name], problem) for name, value in values.items()
                if (problem := RUN_OPTIONS[name].problem(value)) is not None]
    if problems:
        raise OptionError(problems)
    return {name: RUN_OPTIONS[name].normalized(value) for name, value in values.items()}


def _check_request(request) -> None:
    """RunRequest's ``__post_init__``: every field checked once, where a request is made
    (the CLI, the API, a sweep's tasks and the work-precision study all make one)."""
    values = check_run_options({o.name: getattr(request, o.name) for o in request_options()})
    for name, value in values.items():
        setattr(request, name, value)


#: Command-line overrides of the spec's `simulate` section (None = keep): one field per
#: run option with a spec key (:func:`~cdyn.engine.contract.run_options.request_options`),
#: then ``overrides``, the ``--set`` values as given (already applied to the spec;
#: recorded for provenance). Bad values are refused when the request is made
#: (:class:`OptionError`).
RunRequest = dataclasses.make_dataclass(
    "RunRequest",
    [*((o.name, f"{o.kind.__name__} | None", field(default=None)) for o in request_options()),
     ("overrides", "dict | None", field(default=None))],
    namespace={"__post_init__": _check_request,
               "__doc__": "Command-line overrides of the spec's `simulate` section (None = "
                          "keep); fields from the run option records.",
               "__module__": __name__},
)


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
    """The spec's `simulate` options with the request's overrides applied, refusing what
    depends on the spec as bad input (exit 2); each value on its own was checked when the
    request was made (:func:`check_run_options`)."""
    problems = []
    changes = {o.spec_field: getattr(request, o.name) for o in request_options()
               if getattr(request, o.name) is not None}
    if request.t_end is not None and not request.t_end > spec.simulate.t_start:
        problems.append(Problem("--t-end", f"must be greater than t_start "
                                f"({spec.simulate.t_start:g}), got {request.t_end:g}"))
    options = dataclasses.replace(spec.simulate, **changes)
    record = METHOD_RECORDS.get(options.method)
    if options.formulation == "projection" and record is not None \
            and not record.takes_corrected_state:
        problems.append(Problem("--method" if request.method else "simulate.method",
                                "the projection formulation corrects the solver's state after "
                                f"every step, which {options.method} (its state out of reach) "
                                f"cannot take; use {spoken_list(correcting_methods())}"))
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
    simulate = dataclasses.asdict(options)
    if not options.sensitivities:  # a run without them hashes as before they existed
        del simulate["sensitivities"], simulate["sensitivity_error_control"]
    if not simulate["atol_coordinates"]:
        # absent unless given: the digest of every run that does not use it is unchanged
        del simulate["atol_coordinates"]
    doc = {
        "spec_text": spec.text,
        "cdyn_version": __version__,
        "parameters": {k: v.hex() for k, v in float_values(spec.parameter_values).items()},
        "simulate": simulate,
        "output": dataclasses.asdict(spec.output),
        "checkpoint_every": checkpoint.every if checkpoint is not None else None,
    }
    text = json.dumps(doc, sort_keys=True, default=str)
    doc.pop("spec_text")  # stored on its own (spec_text attribute)
    return {"input_sha256": hashlib.sha256(text.encode()).hexdigest(),
            "input": json.dumps(doc, sort_keys=True, default=str)}

