"""The worker side of a sweep: run one task and publish its result file (or, in a
summary-only sweep, only return its row).

The worker writes a staging file (through the atomic writers of :mod:`cdyn.engine.io`),
adds the input hash and its summary row to the root attributes, fsyncs and renames it onto
the final name: a result is complete or absent, never half-written, and two workers never
write one file. Each worker process derives the model of a spec once and reuses it, with
its compiled library and initial states, for every later task of that spec
(:mod:`.reuse`). :func:`worker_init` is the initialiser of local worker processes (the
driver hands it to the executor).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import uuid
from collections import Counter
from pathlib import Path

from cdyn.engine import __version__
from cdyn.engine.analysis.verdicts import VERDICTS
from cdyn.engine.batch.reuse import WorkerCache
from cdyn.engine.batch.rows import Status, new_row, row_attrs
from cdyn.engine.batch.store import PARTS_DIR, STORE_NAME, collect
from cdyn.engine.batch.tasks import FORMAT_VERSION, Task
from cdyn.engine.errors import EXIT_SIGTERM, CdynError, SpecError, UsageError
from cdyn.engine.integrate.trajectory import WorkLimit
from cdyn.engine.interrupts import Interrupted, clear_pending, raising, worker_handlers
from cdyn.engine.io.hdf5 import TMP_PREFIX, set_attrs, write_atomic
from cdyn.engine.io.records import publish_with_attrs
from cdyn.engine.run.request import RunRequest
from cdyn.engine.run.simulate import Simulation, events_summary, run, simulate

#: Format of the record a task writes when it fails before producing a result.
FAILURE_FORMAT = "cdyn.sweep-failure"
#: Longest message of an unexpected exception kept in a row.
MESSAGE_LIMIT = 300
#: What the run writer appends to a write failure; not true of a task's result, which
#: never had an earlier version under its staging name.
_KEPT_NOTE = " (an earlier result under that name is kept)"


class WorkerTerminated(BaseException):
    """SIGTERM in a worker process while a task runs: unwind at once, removing the staging
    file. Not :class:`~cdyn.engine.interrupts.Interrupted`: the run layer catches that to
    keep a partial result or to name the stage it stopped, and a terminated worker must do
    neither."""


#: State of this worker process: whether a task runs, whether the process is a local pool
#: worker (it exits after a stop instead of taking the next task), the sweep folder.
_ACTIVE: dict = {"task": False, "pool_worker": False, "folder": None}
#: The models, libraries and initial states this process derived (see :mod:`.reuse`).
CACHE = WorkerCache()


def _worker_sigterm(signum, frame):
    if _ACTIVE["task"]:
        raise WorkerTerminated()
    os._exit(EXIT_SIGTERM)  # idle: nothing to clean up


def _remove_own_temporaries() -> None:
    """Remove this process's staging/temporary files (their names carry its pid)."""
    if _ACTIVE["folder"] is not None:
        folder = Path(_ACTIVE["folder"])
        for where in (folder, folder / PARTS_DIR):  # task files, a store's parts
            for path in where.glob(f"{TMP_PREFIX}*.{os.getpid()}.*"):
                with contextlib.suppress(OSError):
                    path.unlink()


def _unraisable(hook_args) -> None:
    # SIGTERM raised inside a finalizer (a gc callback, e.g. h5py closing an object) is
    # swallowed by Python instead of unwinding the task: clean up and exit here instead.
    if isinstance(hook_args.exc_value, WorkerTerminated):
        _remove_own_temporaries()
        os._exit(EXIT_SIGTERM)
    sys.__unraisablehook__(hook_args)


def worker_init() -> None:
    """Initialiser of local worker processes.

    SIGINT is ignored: a terminal's Ctrl-C reaches the whole process group, and the driver
    alone decides what stops (it terminates the workers with SIGTERM). SIGTERM unwinds a
    running task through its ``finally`` blocks (Python's default would skip them and leave
    the staging file)."""
    worker_handlers(_worker_sigterm)
    sys.unraisablehook = _unraisable
    _ACTIVE["pool_worker"] = True


def execute_task(task: Task, folder: str, files: bool = True, store: bool = False) -> dict:
    """Run one task and publish its result file; return its summary row.

    With ``files=False`` (a summary-only sweep) nothing is written: the row is the whole
    result (the driver keeps it in the folder's row journal and the summary). With
    ``store=True`` as well (a store sweep) the trajectory is kept for the part of the
    chunk (:func:`cdyn.engine.batch.store.collect`), which the end of the chunk publishes
    (:func:`cdyn.engine.batch.store.finish_chunk`).

    Never raises for a task's own failure (bad parameter value, numerical failure): the row
    (and a small failure record under the result's name) says ``failed`` and why. An
    interrupted run (SIGINT/SIGTERM during integration) publishes nothing and returns
    status ``interrupted``. Two kinds of failure publish nothing either, so that a re-run
    computes the task again: an unexpected exception (a bug: the row says
    ``internal error: TYPE: message``) and a result that cannot be written (disk full,
    file size limit, I/O error, permissions: the row carries ``not_run`` and the message
    names the task's final file). A run stopped by its wall-time budget is published with
    ``retryable`` set (the budget depends on the machine's load): resume recomputes it.

    Returns
    -------
    dict
        The summary row (see :func:`cdyn.engine.batch.rows.new_row`).
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    final = Path(folder) / task.file_name
    # pid (for _remove_own_temporaries) and a random part: never the name of a staging
    # file another process (a reused pid, another host on a shared folder) still writes.
    stage = final.with_name(f"{TMP_PREFIX}{final.name}.{os.getpid()}."
                            f"{uuid.uuid4().hex[:12]}.stage.h5")
    row = new_row(task, Status.FAILED, "", with_file=files)
    if store:
        row["file"] = STORE_NAME
    _ACTIVE["task"], _ACTIVE["folder"] = True, str(folder)
    stopped = False  # a signal stopped this worker: it exits after cleaning up
    try:
        try:
            _compute(task, stage if files else None, row, store)
        except Interrupted:  # outside the integration (setup, the write): not a result
            row["status"] = Status.INTERRUPTED
        except CdynError as exc:
            stage.unlink(missing_ok=True)
            if _is_write_failure(exc):
                return _not_written(row, str(exc), stage, final)
            row["message"] = ("; ".join(exc.lines()) if isinstance(exc, SpecError)
                              else str(exc))
        except Exception as exc:  # a bug, not a result of the task: retried by a re-run
            stage.unlink(missing_ok=True)
            row.update(status=Status.FAILED, message=f"internal error: "
                       f"{type(exc).__name__}: {_one_line(exc)}", unpublished=True)
            return row
        if row["status"] == Status.INTERRUPTED:
            stopped = True
            return row
        row["cost"]["wall_s"] = time.perf_counter() - started
        # The worker's CPU time (all its threads): with wall_s, how loaded the machine was.
        row["cost"]["cpu_s"] = time.process_time() - cpu_started
        return _publish(task, stage, final, row) if files else row
    except BaseException:  # WorkerTerminated, KeyboardInterrupt, SystemExit
        stopped = True
        raise
    finally:
        _ACTIVE["task"] = False
        stage.unlink(missing_ok=True)
        if stopped and _ACTIVE["pool_worker"]:
            # A local worker that was told to stop (SIGTERM, or a signal that interrupted
            # the run) exits now rather than take the next task of a cancelled sweep.
            os._exit(EXIT_SIGTERM)


def _compute(task: Task, stage: Path | None, row: dict, store: bool = False) -> None:
    """Compute the task into ``stage`` (None: write nothing; ``store``: keep the
    trajectory for the chunk's part), filling ``row``."""
    spec = task.load()
    if task.kind == "run":
        _run_task(spec, task, stage, row, store)
    else:
        _equilibria_task(spec, stage, row)


def _is_write_failure(exc: CdynError) -> bool:
    """Whether ``exc`` is a writer's "cannot write ...": the io layer raises it from the
    OSError the system gave (disk full, file size limit, I/O error, permissions), which
    stays its context; a failure of the environment, not of the task."""
    return isinstance(exc, UsageError) and isinstance(exc.__context__, OSError)


def _not_written(row: dict, message: str, stage: Path, final: Path) -> dict:
    """The row of a task whose result could not be written: not a result (nothing is
    published, a re-run computes it), the message naming the task's final file."""
    message = message.replace(str(stage), str(final)).replace(_KEPT_NOTE, "")
    row.update(status=Status.FAILED, message=message, not_run=True, unpublished=True)
    return row


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if not text:
        return "(no message)"
    return text if len(text) <= MESSAGE_LIMIT else text[:MESSAGE_LIMIT] + "..."


def _run_task(spec, task: Task, stage: Path | None, row: dict, store: bool = False) -> None:
    """Run the task on the worker's shared model of its spec (:data:`CACHE`); write the
    result file to ``stage`` unless it is None (``store``: keep the trajectory for the
    chunk's part instead)."""
    request = RunRequest(**task.request)
    model, state = CACHE.model(spec)

    def keep(sim: Simulation) -> None:
        CACHE.keep(spec, model, sim.state, sim.library)

    if stage is None:
        status, message, limit, metrics, solver, events = _simulate_only(
            spec, request, model, state, keep, (lambda sim: collect(task, sim)) if store
            else None)
    else:
        result = run(spec, stage, request, progress=False, model=model, state=state,
                     on_simulation=keep)
        status, message, limit = result.status, result.message, result.limit
        metrics, solver = result.summary["metrics"], result.summary["solver"]
        events = result.summary.get("events")
    if status == Status.INTERRUPTED:
        row["status"] = Status.INTERRUPTED
        return
    row.update(status=Status(status), message=message)
    if status == Status.FAILED and limit == WorkLimit.MAX_WALL_TIME:
        # How far a run gets in its wall-time budget (simulate.max_wall_time) depends on
        # the machine's load: resume computes it again.
        row["retryable"] = True
    row["metrics"] = {k: float(v) for k, v in metrics.items()}
    row["cost"] = {"n_steps": int(solver["n_steps"]), "nfev": int(solver["nfev"]),
                   "setup_s": float(solver["setup_s"]),
                   "integrate_s": float(solver["integrate_s"]),
                   "t_reached": float(solver["t_reached"])}
    row["backend"] = solver["backend"]
    if events is not None:  # a spec with `events`: how many of each kind this task found
        row["events"] = {"count": int(events["count"]),
                         **{kind: int(k) for kind, k in events["by_kind"].items()}}


def _simulate_only(spec, request: RunRequest, model, state, keep, kept=None) -> tuple:
    """A run with nothing written: (status, message, limit, metrics, solver info, the
    summary's ``events`` or None for a spec without); ``kept(sim)``, when given, takes the
    trajectory before the simulation is closed.

    As :func:`cdyn.engine.run.simulate.run` minus the write: SIGINT/SIGTERM outside the
    integration raise Interrupted (not a result), inside it the run ends ``interrupted``;
    a streamed run's spool files are removed."""
    clear_pending()
    with raising():
        try:
            # audits=False: the row keeps no notes and no stiffness indicator
            sim = simulate(spec, request, progress=False, model=model, stream=True,
                           state=state, audits=False)
        except Interrupted:
            clear_pending()
            raise
        try:
            keep(sim)
            traj = sim.traj
            if kept is not None and traj.status != Status.INTERRUPTED:
                kept(sim)
            # as a run file's summary (cdyn.engine.run.simulate._summary): unilateral rows
            # count their impacts, contacts and releases too
            events = events_summary(traj.events, bool(spec.unilateral)) \
                if spec.events or spec.unilateral else None
            return (traj.status, traj.message, traj.limit, sim.metrics, sim.solver_info,
                    events)
        finally:
            sim.close()


def _equilibria_task(spec, stage: Path | None, row: dict) -> None:
    # imported here: the analysis (scipy.linalg, sympy.polys, ...) is not needed by run
    # tasks, and every local worker process starts by importing this module
    from cdyn.engine.analysis.classify import analyze, write

    t0 = time.perf_counter()
    doc, notes = analyze(spec)
    if stage is not None:
        write(doc, notes, stage, spec)
    counts = Counter(s["verdict"] for s in doc["sets"])
    # Every verdict gets a column (zero when absent), so summaries of sweeps line up.
    row["verdicts"] = {v: int(counts.get(v, 0)) for v in VERDICTS}
    row["verdicts"]["sets"] = len(doc["sets"])
    row["cost"] = {"analysis_s": time.perf_counter() - t0}
    row.update(status=Status.OK, message=f"{len(doc['sets'])} equilibrium set(s)")


def _write_failure(stage: Path, task: Task, row: dict) -> None:
    """A small record under the result's name: the task failed, and why."""
    def fill(f):
        set_attrs(f, {"format": FAILURE_FORMAT, "format_version": FORMAT_VERSION,
                      "status": str(Status.FAILED), "message": row["message"],
                      "cdyn_version": __version__, "spec_name": task.spec_name,
                      "spec_text": task.spec_text, "spec_source": task.spec_source,
                      "parameters": json.dumps(task.parameters, sort_keys=True)})

    write_atomic(stage, fill)


def _publish(task: Task, stage: Path, final: Path, row: dict) -> dict:
    """Publish the staging file (a failure record when the task wrote none) with the row
    in its attributes; a write failure makes the row "not run"."""
    try:
        if not stage.exists():
            _write_failure(stage, task, row)
        publish_with_attrs(stage, final, row_attrs(task, row))
    except UsageError as exc:
        return _not_written(row, str(exc), stage, final)
    except OSError as exc:
        return _not_written(row, f"cannot write {stage}: {exc.strerror or exc}", stage,
                            final)
    return row


def _preload() -> None:
    """Import what every run task needs (sympy and the spec reader, the derivation, h5py)
    with this module: the local pool's forkserver imports it once and forks each worker
    from that process, so the workers start with them loaded instead of importing them
    in their first tasks, each on its own (the equilibria analysis is left to equilibria
    tasks, see :func:`_equilibria_task`)."""
    import cdyn.engine.numeric.derive  # noqa: F401  (sympy, the model)
    import cdyn.engine.numeric.lambdified  # noqa: F401
    import cdyn.engine.spec.document  # noqa: F401  (the spec reader, PyYAML)
    from cdyn.engine.io.hdf5 import preload

    preload()


_preload()

