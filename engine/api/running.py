"""``cdyn.run``: one run of a spec, held in memory or written to its result file.

With ``output`` the run is exactly ``cdyn run`` (the same engine call: a spec file that
ran before on the compiled backend starts warm, and the HDF5 file is written
atomically); the returned :class:`~cdyn.engine.api.result.Result` reads its arrays from
that file on first use. Without ``output`` nothing is written: the run is computed by the
same :func:`~cdyn.engine.run.simulate.simulate` and its arrays are kept in memory.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping
from pathlib import Path

from cdyn.engine.api.loading import (
    OverrideValue,
    SpecLike,
    WarnFn,
    as_spec,
    override_strings,
    python_warning,
)
from cdyn.engine.api.result import Result, from_simulation
from cdyn.engine.errors import UsageError


def run(spec: SpecLike, *, output: str | os.PathLike | bool | None = None,
        t_end: float | None = None, method: str | None = None,
        formulation: str | None = None, rtol: float | None = None,
        atol: float | None = None, backend: str | None = None,
        overrides: Mapping[str, OverrideValue] | None = None, progress: bool = False,
        checkpoint_every: float | None = None, resume: bool = False,
        warn: WarnFn | None = None) -> Result:
    """Integrate a spec from consistent initial data (``cdyn run``).

    Parameters
    ----------
    spec : path or Spec
        A spec file, or a spec from :func:`cdyn.load`.
    output : path, True, or None
        Write the result file there (True: ``outputs/<spec name>.h5``, as ``cdyn run``);
        None (default): write nothing, keep the arrays in memory.
    t_end, method, formulation, rtol, atol, backend : optional
        Replace the spec's ``simulate`` values (``--t-end``, ``--method``, ...).
    overrides : mapping of str to str or number, optional
        Parameter values (``--set``); only with a spec given as a path.
    progress : bool
        Show the progress line on a terminal.
    checkpoint_every : float, optional
        Write a checkpoint every this much simulated time (needs ``output``).
    resume : bool
        Continue from the checkpoint of ``output`` (needs ``checkpoint_every``).
    warn : callable, optional
        Receives the spec's warning lines (default: :class:`~.loading.SpecWarning`).

    Returns
    -------
    Result
        ``status`` "ok", "failed" (numerical failure: the computed part is kept, the
        message says where and why) or "interrupted"; a failed run does not raise.

    Raises
    ------
    SpecError, UsageError
        Bad spec, options, initial data or output (nothing written).
    """
    for name, value in (("t_end", t_end), ("rtol", rtol), ("atol", atol)):
        if value is not None and not (isinstance(value, numbers.Real)
                                      and math.isfinite(value)):
            raise UsageError(f"{name}: must be a finite number, got {value!r}")
    from cdyn.engine.run.request import RunRequest

    # as the CLI's flags: floats (an int t_end would hash as another input)
    t_end, rtol, atol = (None if v is None else float(v) for v in (t_end, rtol, atol))
    request = RunRequest(method=method, rtol=rtol, atol=atol, t_end=t_end,
                         formulation=formulation, backend=backend,
                         overrides=override_strings(overrides))
    if output is None or output is False:
        if checkpoint_every is not None or resume:
            raise UsageError("checkpoint_every / resume: a checkpointed run needs output=")
        return _in_memory(as_spec(spec, overrides, warn), request, progress)
    path = None if output is True else Path(output)
    options = {"progress": progress, "checkpoint_every": checkpoint_every, "resume": resume}
    if isinstance(spec, str | os.PathLike):
        from cdyn.engine.run.warm import run_file

        # Warm when this input ran before on the compiled backend (engine/run/warm.py).
        done = run_file(Path(spec), request.overrides, path, request,
                        warn=warn or python_warning, **options)
    else:
        from cdyn.engine.run.simulate import run as run_spec

        done = run_spec(as_spec(spec, overrides, warn), path, request, **options)
    return Result(done.summary.get("spec", ""), done.status, done.message, done.exit_code,
                  output=done.output, summary=done.summary, limit=done.limit,
                  cause=done.cause)


def _in_memory(spec, request, progress: bool) -> Result:
    """The run computed by ``simulate`` (nothing written), its arrays in memory."""
    from cdyn.engine.run.simulate import simulate

    sim = simulate(spec, request, progress)
    traj = sim.traj
    # The shape of `cdyn run --json`'s summary, with no output file.
    summary = {
        "spec": spec.name, "status": traj.status, "message": traj.message, "output": None,
        "n_samples": len(traj.t), "metrics": sim.metrics, "solver": sim.solver_info,
        "initial": {"solved": sim.state.solved, "notes": sim.notes,
                    "moved": [list(m) for m in sim.state.moved]},
        "input_sha256": sim.inputs.get("input_sha256", ""),
    }
    return from_simulation(sim, None, summary)
