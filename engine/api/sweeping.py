"""``cdyn.sweep``: a spec over a grid or random sample of parameters and initial data,
one result file per task in a folder (or only the summary), run in parallel and resumable
(``cdyn sweep``).

The sweep's variables are given as on the command line (``"k=0:1:5"``) or as a mapping
(``grid={"k": "0:1:5"}`` or ``{"k": [0.5, 1.0]}``); flags of one kind replace the spec's
``sweep:`` entries of that kind. :class:`SweepResult` says what ran and reads the summary
(docs/results-format.md) with :meth:`SweepResult.summary`.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence, Sized
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from cdyn.engine.api.loading import OverrideValue, SpecLike, WarnFn, as_spec, override_strings
from cdyn.engine.errors import UsageError
from cdyn.engine.io.output_guard import refuse_input_as_output
from cdyn.engine.spec.sweep_syntax import MAX_TASKS

if TYPE_CHECKING:
    from cdyn.engine.batch.report import SweepOutcome

#: Swept variables: ``["k=0:1:5", ...]`` or ``{"k": "0:1:5"}`` / ``{"k": [0.5, 1.0]}``.
Variables = Sequence[str] | Mapping[str, str | Sequence[float]]


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    outcome : SweepOutcome
        The driver's record: ``rows`` (one summary row per finished task), ``counts``
        (tasks by status, ``resumed``, ``not run``), ``folder``, ``exit_code``.
    """

    outcome: SweepOutcome

    @property
    def folder(self) -> Path:
        return self.outcome.folder

    @property
    def exit_code(self) -> int:
        """0 all tasks ok, 3 some failed or did not run, 130/143 interrupted."""
        return self.outcome.exit_code

    @property
    def rows(self) -> list[dict]:
        return self.outcome.rows

    @property
    def counts(self) -> dict[str, int]:
        return self.outcome.counts

    def table(self) -> str:
        """The status table ``cdyn sweep`` prints."""
        from cdyn.engine.batch.report import status_table

        return status_table(self.outcome)

    def summary(self) -> dict:
        """``summary.h5`` as arrays: ``status``, ``file``, ``inputs`` (name -> array),
        ``metrics``, ``cost``, ``verdicts``, ``attrs`` (one entry per task)."""
        from cdyn.engine.batch.summary import read_summary

        return read_summary(self.folder)


def variable_flags(values: Variables | None, kind: str) -> list[str] | None:
    """Swept variables as the flag texts ``NAME=VALUE`` the sweep planner reads."""
    if values is None:
        return None
    if isinstance(values, str):
        raise UsageError(f"{kind}: expected a list of NAME=VALUE texts or a mapping, got a "
                         "string")
    if not isinstance(values, Mapping):
        return [str(v) for v in values]
    flags = []
    for name, value in values.items():
        if isinstance(value, str):
            flags.append(f"{name}={value}")
            continue
        # Counted before any value is made: range(10**7) built 6.1 GB of text before the
        # task limit refused it.
        size = len(value) if isinstance(value, Sized) else None
        if size is not None and size > MAX_TASKS:
            raise UsageError(f"{kind}: {name}: {size} values exceed the limit of {MAX_TASKS} "
                             "tasks")
        taken = list(itertools.islice(iter(value), MAX_TASKS + 1))
        if len(taken) > MAX_TASKS:
            raise UsageError(f"{kind}: {name}: more than {MAX_TASKS} values (the limit of "
                             "tasks)")
        flags.append(f"{name}=" + ",".join(repr(float(v)) for v in taken))
    return flags


def sweep(spec: SpecLike, *, grid: Variables | None = None, random: Variables | None = None,
          initial: Variables | None = None, samples: int | None = None,
          seed: int | None = None, task: str | None = None,
          output: str | os.PathLike | None = None, workers: int | None = None,
          scheduler: str | None = None, force: bool = False,
          overrides: Mapping[str, OverrideValue] | None = None,
          t_end: float | None = None, progress: bool = False,
          warn: WarnFn | None = None, summary_only: bool = False,
          store: bool = False) -> SweepResult:
    """Run a spec over a grid / random sample (``cdyn sweep``).

    Parameters
    ----------
    spec : path or Spec
    grid : list of str or mapping, optional
        Parameter axes ``NAME=START:STOP:NUM`` or ``NAME=v1,v2,...``; the tasks are their
        product (``--grid``).
    random : list of str or mapping, optional
        Random parameters ``NAME=uniform(a,b)`` | ``normal(mu,sigma)`` | ``loguniform(a,b)``
        (``--random``; needs ``samples``).
    initial : list of str or mapping, optional
        Initial values ``q.X=...`` / ``q_dot.X=...``: an axis or a distribution; a leading
        ``+`` adds it to the spec's value.
    samples, seed : int, optional
        Draws of the random variables and their seed (a chosen seed is recorded).
    task : {"run", "equilibria"}, optional
    output : path, optional
        The sweep folder (default ``outputs/<spec name>-sweep``).
    workers, scheduler : optional
        Local worker processes (default: the CPUs), or a Dask scheduler (``"local"`` or
        ``"tcp://host:8786"``, needs ``pip install 'cdyn[dask]'``).
    force : bool
        Recompute tasks whose result exists (default: resume, skipping them).
    overrides : mapping, optional
        Fixed parameter values for every task (``--set``); not a swept one.
    t_end : float, optional
        Final time of every run.
    summary_only : bool
        Write no result file per task, only the summary (``--summary-only``): for sweeps
        of many short tasks. The rows are kept as they arrive in
        ``summary-rows.jsonl``, which a re-run resumes from.
    store : bool
        Keep every task's trajectory in one store, ``<folder>/trajectories.h5`` (a
        ``task`` dimension, the swept inputs as coordinates; :func:`open_sweep` opens it),
        instead of one result file per task (``--store``): for sweeps of many short
        tasks. Each chunk of tasks is written once, to ``trajectories.parts/``, which a
        re-run resumes from. Run tasks only.

    Raises
    ------
    SpecError, UsageError
        Bad spec, variables or options (nothing run); the folder is locked by another sweep.
    """
    from cdyn.engine.batch.driver import run_sweep
    from cdyn.engine.batch.executors import make_executor
    from cdyn.engine.batch.plan import make_plan, saved_seed
    from cdyn.engine.batch.tasks import make_tasks
    from cdyn.engine.batch.worker import worker_init
    from cdyn.engine.run.request import RunRequest, check_run_options, resolve_options

    # the run option's one check, as `cdyn run` does; a float (1 and 1.0 are one task input)
    t_end = check_run_options({"t_end": t_end})["t_end"]
    sets = override_strings(overrides)
    loaded = as_spec(spec, overrides, warn)
    folder = Path(output) if output is not None else Path("outputs") / f"{loaded.name}-sweep"
    refuse_input_as_output(folder, [loaded.source], "-o")
    plan = make_plan(loaded, grid=variable_flags(grid, "grid"),
                     random=variable_flags(random, "random"),
                     initial=variable_flags(initial, "initial"), samples=samples, seed=seed,
                     task=task, saved_seed=saved_seed(folder))
    overlap = set(sets) & set(plan.names)
    if overlap:
        raise UsageError(f"--set {sorted(overlap)[0]}: the parameter is also swept")
    sized = sorted(set(plan.names) & set(loaded.index_parameters))
    if store and sized:
        # the store's variables have one width for every task (task, t, coordinate):
        # tasks of different sizes cannot share them
        raise UsageError(f"--store: {sized[0]} sets the number of coordinates, so the "
                         "tasks' trajectories have different widths; sweep it without "
                         "--store (one result file per task)")
    if plan.task == "run":
        # e.g. t_end <= t_start: refused before any task runs
        resolve_options(loaded, RunRequest(t_end=t_end, overrides=sets))
    tasks = make_tasks(loaded, plan, sets, {"t_end": t_end})
    return SweepResult(run_sweep(tasks, folder, make_executor(workers, scheduler, worker_init),
                                 force=force, progress=progress, plan=plan,
                                 summary_only=summary_only, store=store))


def open_sweep(path: str | os.PathLike):
    """The trajectory store of a sweep (``cdyn sweep --store``) as an ``xarray.Dataset``.

    Parameters
    ----------
    path : path
        The store (``trajectories.h5``) or the sweep folder holding it.

    Returns
    -------
    xarray.Dataset
        Dimension ``task`` (the task indices) with the swept inputs, ``n_samples`` and
        ``status`` on it; ``q``, ``q_dot`` (task, t, coordinate), the residuals and the
        other per-sample variables (docs/results-format.md). Read lazily from the file.

    Raises
    ------
    UsageError
        xarray or h5netcdf is not installed (``pip install 'cdyn[xarray]'``), or ``path``
        is not a whole sweep store.
    """
    from cdyn.engine.batch.store import STORE_NAME
    from cdyn.engine.io.hdf5 import open_result
    from cdyn.engine.io.sweep_store import STORE_FORMAT

    path = Path(path)
    if path.is_dir():
        path = path / STORE_NAME
    with open_result(path, STORE_FORMAT, "open_sweep"):
        pass  # refuses a missing, foreign or incomplete file with one line
    try:
        import h5netcdf  # noqa: F401
        import xarray
    except ImportError as exc:
        raise UsageError(f"open_sweep needs xarray and h5netcdf ({exc.name} is not "
                         "installed): pip install 'cdyn[xarray]'") from None
    return xarray.open_dataset(path, engine="h5netcdf")


def batch(specs: Sequence[str | os.PathLike], output: str | os.PathLike, *,
          task: str = "run", workers: int | None = None, scheduler: str | None = None,
          force: bool = False, overrides: Mapping[str, OverrideValue] | None = None,
          progress: bool = False, warn: WarnFn | None = None) -> SweepResult:
    """Run a list of specs in parallel, one result file each, with a summary
    (``cdyn batch``).

    Parameters
    ----------
    specs : sequence of paths
        The spec files.
    output : path
        The result folder (it may not be one of the specs).
    task : {"run", "equilibria"}
    workers, scheduler, force, progress : optional
        As for :func:`sweep`.
    overrides : mapping, optional
        Parameter values for every spec (``--set``).

    Raises
    ------
    SpecError, UsageError
        A bad spec, task or folder (nothing run).
    """
    from cdyn.engine.batch.driver import run_sweep
    from cdyn.engine.batch.executors import make_executor
    from cdyn.engine.batch.tasks import batch_tasks
    from cdyn.engine.batch.worker import worker_init
    from cdyn.engine.spec.sweep_syntax import TASK_KINDS

    if task not in TASK_KINDS:
        raise UsageError(f"--task: expected one of {', '.join(TASK_KINDS)}, got '{task}'")
    paths = [Path(p) for p in specs]
    folder = Path(output)
    refuse_input_as_output(folder, paths, "-o")
    loaded = [as_spec(p, overrides, warn) for p in paths]
    tasks = batch_tasks(loaded, override_strings(overrides), kind=task)
    return SweepResult(run_sweep(tasks, folder, make_executor(workers, scheduler, worker_init),
                                 force=force, progress=progress))
