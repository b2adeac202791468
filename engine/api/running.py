"""``cdyn.run``: one run of a spec, held in memory or written to its result file.

With ``output`` the run is exactly ``cdyn run`` (the same engine call: a spec file that
ran before on the compiled backend starts warm, and the HDF5 file is written
atomically); the returned :class:`~cdyn.engine.api.result.Result` reads its arrays from
that file on first use. Without ``output`` nothing is written: the run is computed by the
same :func:`~cdyn.engine.run.simulate.simulate` and its arrays are kept in memory.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from cdyn.engine.api.loading import (
    OverrideValue,
    SpecLike,
    WarnFn,
    as_spec,
    check_spec_argument,
    override_strings,
    python_warning,
)
from cdyn.engine.api.options import options_doc, with_run_options
from cdyn.engine.api.result import Result, from_simulation
from cdyn.engine.contract.run_options import RUN_OPTIONS, request_options
from cdyn.engine.errors import UsageError


def run(spec: SpecLike, *, output: str | os.PathLike | bool | None = None,
        overrides: Mapping[str, OverrideValue] | None = None, progress: bool = False,
        warn: WarnFn | None = None, **options) -> Result:
    """Integrate a spec from consistent initial data (``cdyn run``).

    Parameters
    ----------
    spec : path or Spec
        A spec file, or a spec from :func:`cdyn.load`.
    output : path, True, or None
        Write the result file there (True: ``outputs/<spec name>.h5``, as ``cdyn run``);
        None (default): write nothing, keep the arrays in memory.
    overrides : mapping of str to str or number, optional
        Parameter values (``--set``); only with a spec given as a path.
    progress : bool
        Show the progress line on a terminal.
    warn : callable, optional
        Receives the spec's warning lines (default: :class:`~.loading.SpecWarning`).
    **options
        The run options, one keyword each (the records of
        :mod:`cdyn.engine.contract.run_options`; ``inspect.signature(cdyn.run)`` lists
        them), None for the spec's value:

{options}

    Returns
    -------
    Result
        ``status`` "ok", "failed" (numerical failure: the computed part is kept, the
        message says where and why) or "interrupted"; a failed run does not raise.

    Raises
    ------
    SpecError, UsageError
        Bad spec, options, initial data or output (nothing written); a bad option value
        is an :class:`~cdyn.engine.run.request.OptionError` naming its keyword.
    TypeError
        A keyword that is no run option.
    """
    for name in options:
        if name not in RUN_OPTIONS:
            raise TypeError(f"run() got an unexpected keyword argument '{name}'")
    from cdyn.engine.run.request import RunRequest, check_run_options

    given = {o.name: options.get(o.name, o.default) for o in RUN_OPTIONS.values()}
    # Each value checked once: the run's own options here, the spec's in the RunRequest.
    run_only = check_run_options({name: value for name, value in given.items()
                                  if RUN_OPTIONS[name].spec_key is None})
    check_spec_argument(spec)
    if not (output is None or isinstance(output, bool | str | os.PathLike)):
        raise TypeError(f"output: expected a file path, True (outputs/<spec name>.h5) or "
                        f"None (in memory), got {type(output).__name__}")
    request = RunRequest(**{o.name: given[o.name] for o in request_options()},
                         overrides=override_strings(overrides))
    checkpoint_every, resume = run_only["checkpoint_every"], run_only["resume"]
    if output is None or output is False:
        if checkpoint_every is not None or resume:
            raise UsageError("checkpoint_every / resume: a checkpointed run needs output=")
        return _in_memory(as_spec(spec, overrides, warn), request, progress)
    path = None if output is True else Path(output)
    how = {"progress": progress, "checkpoint_every": checkpoint_every, "resume": resume}
    if isinstance(spec, str | os.PathLike):
        from cdyn.engine.run.warm import run_file

        # Warm when this input ran before on the compiled backend (engine/run/warm.py).
        done = run_file(Path(spec), request.overrides, path, request,
                        warn=warn or python_warning, **how)
    else:
        from cdyn.engine.run.simulate import run as run_spec

        done = run_spec(as_spec(spec, overrides, warn), path, request, **how)
    return Result(done.summary.get("spec", ""), done.status, done.message, done.exit_code,
                  output=done.output, summary=done.summary, limit=done.limit,
                  cause=done.cause)


# What inspect.signature, help() and IDEs show: one keyword per run option record.
run.__signature__ = with_run_options(run)
if run.__doc__:  # None under python -OO
    run.__doc__ = run.__doc__.format(options=options_doc(indent=8))


def _in_memory(spec, request, progress: bool) -> Result:
    """The run computed by ``simulate`` (nothing written), its arrays in memory."""
    from cdyn.engine.run.simulate import events_summary, simulate

    sim = simulate(spec, request, progress)
    traj = sim.traj
    # The shape of `cdyn run --json`'s summary, with no output file.
    summary = {
        "spec": spec.name, "status": traj.status, "message": traj.message, "output": None,
        "n_samples": len(traj.t), "metrics": sim.metrics, "solver": sim.solver_info,
        "initial": {"solved": sim.state.solved, "notes": sim.notes,
                    "moved": [list(m) for m in sim.state.moved]},
        "input_sha256": sim.inputs.get("input_sha256", ""),
        **({"events": events_summary(traj.events)} if spec.events else {}),
    }
    return from_simulation(sim, None, summary)
