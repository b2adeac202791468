"""`cdyn sweep` and `cdyn batch`: the driver, which dispatches tasks to an executor,
resumes finished ones and writes the summary.

Re-running the same sweep skips every task whose file carries the same input hash
(``force=True`` recomputes). Only the driver writes ``summary.h5`` and ``summary.csv``,
under an exclusive lock on the folder. SIGINT/SIGTERM in the driver stop the dispatch: the
executor cancels what has not run and stops what is running, and the summary lists every
result that was published.
"""

from __future__ import annotations

import contextlib
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from cdyn.engine.batch.executors import Executor, WorkerLost
from cdyn.engine.batch.folder import adopt_moved_results, folder_lock, remove_temporaries
from cdyn.engine.batch.plan import SweepPlan, save_seed
from cdyn.engine.batch.prebuild import warm_compiled_cache
from cdyn.engine.batch.progress import Progress
from cdyn.engine.batch.report import SweepOutcome
from cdyn.engine.batch.rows import Status, new_row, place, read_result_row
from cdyn.engine.batch.summary import write_summary
from cdyn.engine.batch.tasks import Task
from cdyn.engine.batch.worker import execute_task
from cdyn.engine.errors import EXIT_NUMERICAL, EXIT_OK, UsageError
from cdyn.engine.interrupts import Interrupted, as_interrupted, clear_pending, ignored, raising

#: Seconds subtracted from the sweep's start when telling results of this sweep from
#: older ones by their mtime (st_mtime granularity: a margin, not a race).
MTIME_MARGIN_S = 1.0


@dataclass
class _Tally:
    """What the driver has counted so far.

    Attributes
    ----------
    rows : dict of int to dict
        The row of each finished task, by task index.
    resumed, executed : int
        Rows found already there / computed in this sweep.
    lost : set of int
        Tasks whose worker died (no row; a re-run computes them).
    unwritten : list of dict
        Rows of results that could not be written (not run; a re-run computes them).
    """

    rows: dict = field(default_factory=dict)
    resumed: int = 0
    executed: int = 0
    lost: set = field(default_factory=set)
    unwritten: list = field(default_factory=list)

    def failed(self) -> int:
        return sum(r["status"] == Status.FAILED for r in self.rows.values())


def run_sweep(tasks: list[Task], folder: Path, executor: Executor, *, force: bool = False,
              progress: bool = True, plan: SweepPlan | None = None) -> SweepOutcome:
    """Run ``tasks`` on ``executor``, skipping finished ones, and write the summary.

    Parameters
    ----------
    tasks : list of Task
    folder : Path
        The sweep folder (created).
    executor : cdyn.engine.batch.executors.Executor
        Not yet started; :func:`run_sweep` enters and closes it. A local pool should be
        given :func:`cdyn.engine.batch.worker.worker_init` as its initialiser.
    force : bool
        Recompute tasks whose result exists.
    plan : SweepPlan, optional
        Recorded in the summary's attributes.

    Raises
    ------
    UsageError
        The folder cannot be created or is locked by another sweep.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create {folder}: {exc.strerror or exc}") from None
    started = time.perf_counter()
    wall_started = time.time() - MTIME_MARGIN_S
    with folder_lock(folder):
        if executor.local:
            remove_temporaries(folder)  # left by a killed earlier sweep (we hold the lock)
        if not force:
            adopt_moved_results(folder, tasks)
        tally, pending = _resume(folder, tasks, force)
        if plan is not None and plan.random:
            save_seed(folder, plan.seed)
        interrupted = _dispatch(pending, folder, executor, tally, Progress(len(tasks),
                                                                            progress))
        # A second Ctrl-C must not lose the record of what finished.
        with ignored():
            if executor.local:
                remove_temporaries(folder)
            _list_published(folder, tasks, tally, wall_started)
            ordered = [tally.rows[i] for i in sorted(tally.rows)]
            counts = Counter(r["status"] for r in ordered)
            counts["resumed"] = tally.resumed
            counts["not run"] = len(tasks) - len(ordered)
            write_summary(folder, ordered, tasks, plan, executor.describe(),
                          complete=interrupted is None and not counts["not run"])
    return SweepOutcome(
        folder=folder, rows=ordered, counts=dict(counts), n_tasks=len(tasks),
        elapsed_s=time.perf_counter() - started, executor=executor.describe(),
        exit_code=_exit_code(interrupted, counts),
        interrupted=interrupted.signal_name if interrupted else None,
        executed=tally.executed,
        # After an interrupt the tasks of stopped workers are not lost: they were stopped.
        lost=len(tally.lost - tally.rows.keys()) if interrupted is None else 0,
        seed=plan.seed if plan is not None and plan.random else None,
        seed_origin=plan.seed_origin if plan is not None else "",
        unwritten=sorted(tally.unwritten, key=lambda r: r["index"]))


def _resume(folder: Path, tasks: list[Task], force: bool) -> tuple[_Tally, list[Task]]:
    """The rows of tasks already computed (their file carries the task's input hash) and
    the tasks still to run. A wall-time budget stop (``retryable``) is computed again."""
    tally = _Tally()
    pending = []
    for task in tasks:
        found = None if force else read_result_row(folder / task.file_name)
        if found is not None and found[0] == task.input_hash and not found[1].get(
                "retryable"):
            tally.rows[task.index] = {**found[1], **place(task), "resumed": True}
            tally.resumed += 1
        else:
            pending.append(task)
    return tally, pending


def _dispatch(pending: list[Task], folder: Path, executor: Executor, tally: _Tally,
              display: Progress) -> Interrupted | None:
    """Run ``pending`` on ``executor``, counting each result as it arrives; return the
    interrupt that stopped it, if one did."""
    try:
        with raising(), executor if pending else contextlib.nullcontext():
            # After connecting (a wrong --scheduler fails first) and while a LocalCluster
            # starts; before any task is submitted.
            if pending:
                warm_compiled_cache(pending)
            results = executor.imap_unordered(execute_task, pending,
                                              str(folder)) if pending else ()
            display(len(tally.rows), 0, force=True)
            for position, row, error in results:
                if _count(pending[position], row, error, tally):
                    display(len(tally.rows), tally.failed())
    except (Interrupted, KeyboardInterrupt) as exc:
        clear_pending()  # handled here: the summary says the sweep was interrupted
        return as_interrupted(exc)
    finally:
        display.close()
    return None


def _count(task: Task, row: dict | None, error: BaseException | None, tally: _Tally) -> bool:
    """Count one result of the executor; False when it gives no row (a lost task, a result
    that could not be written)."""
    if isinstance(error, WorkerLost):
        tally.lost.add(task.index)
        return False
    if error is not None:
        row = new_row(task, Status.FAILED, f"internal error in the worker: "
                      f"{type(error).__name__}: {error}")
    if row.get("not_run"):
        tally.unwritten.append(row)  # no row: a re-run computes it
        return False
    if row["status"] != Status.INTERRUPTED:
        tally.rows[task.index] = {**row, "resumed": False}
        tally.executed += 1
    return True


def _list_published(folder: Path, tasks: list[Task], tally: _Tally,
                    wall_started: float) -> None:
    """Tasks that finished while the driver was stopping, or whose worker died after
    publishing its file (their row never arrived), are results like any other: list them
    (a task found here was not lost)."""
    for task in tasks:
        if task.index in tally.rows:
            continue
        path = folder / task.file_name
        found = read_result_row(path)
        if found is not None and found[0] == task.input_hash:
            fresh = path.stat().st_mtime >= wall_started
            tally.rows[task.index] = {**found[1], **place(task), "resumed": not fresh}
            tally.executed += fresh
            tally.resumed += not fresh


def _exit_code(interrupted: Interrupted | None, counts: Counter) -> int:
    if interrupted is not None:
        return interrupted.exit_code
    if counts.get(Status.FAILED) or counts["not run"]:
        return EXIT_NUMERICAL
    return EXIT_OK
