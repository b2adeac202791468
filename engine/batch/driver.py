"""`cdyn sweep` and `cdyn batch`: the driver, which dispatches tasks to an executor,
resumes finished ones and writes the summary.

Re-running the same sweep skips every task whose file (or, in a summary-only sweep, whose
row in the journal, :mod:`.journal`; in a store sweep, whose row in a part of the store,
:mod:`.store`) carries the same input hash (``force=True`` recomputes). Only the driver
writes ``summary.h5`` and ``summary.csv`` (and a store sweep's ``trajectories.h5``), once,
at the end, under an exclusive lock on the folder. SIGINT/SIGTERM in the driver stop the
dispatch: the executor cancels what has not run and stops what is running, and the summary
lists every result that was published.

Tasks go to the workers in chunks (:class:`ChunkSizes`): about :data:`CHUNK_S` of work
each, from the task times seen so far, so a task of a few milliseconds does not pay a
process round trip of its own.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from cdyn.engine.batch.executors import Executor, WorkerLost
from cdyn.engine.batch.folder import adopt_moved_results, folder_lock, remove_temporaries
from cdyn.engine.batch.journal import Journal, read_journal
from cdyn.engine.batch.main_guard import refuse_in_reimport, refuse_unguarded_main
from cdyn.engine.batch.plan import SweepPlan, save_seed
from cdyn.engine.batch.prebuild import warm_compiled_cache
from cdyn.engine.batch.progress import Progress
from cdyn.engine.batch.report import SweepOutcome
from cdyn.engine.batch.rows import Status, new_row, place, read_result_row
from cdyn.engine.batch.store import (
    STORE_NAME,
    combine_store,
    finish_chunk,
    read_done,
    remove_part_temporaries,
    remove_parts,
)
from cdyn.engine.batch.summary import write_summary
from cdyn.engine.batch.tasks import Task
from cdyn.engine.batch.worker import execute_task
from cdyn.engine.errors import EXIT_NUMERICAL, EXIT_OK, UsageError
from cdyn.engine.interrupts import Interrupted, as_interrupted, clear_pending, ignored, raising

#: Seconds subtracted from the sweep's start when telling results of this sweep from
#: older ones by their mtime (st_mtime granularity: a margin, not a race).
MTIME_MARGIN_S = 1.0
#: Seconds of work a chunk of tasks aims at (see ChunkSizes).
CHUNK_S = 1.0
#: Most tasks in one chunk.
MAX_CHUNK = 256


class ChunkSizes:
    """How many tasks the next chunk gets: about :data:`CHUNK_S` of work at the mean task
    time seen so far (1 before any task finished), at most :data:`MAX_CHUNK`, and at most
    an even share of what is left for twice the workers (the last chunks stay small, so
    every worker has work to the end).

    In a summary-only or store sweep a stop loses the finished rows of the chunks in flight
    (one per worker on the local pool, two on Dask: about ``CHUNK_S`` of work each); with
    task files nothing is lost (each file is published as its task ends).
    """

    def __init__(self, workers: int):
        self.workers = max(1, workers)
        self._seconds = 0.0
        self._count = 0

    def observe(self, row: dict) -> None:
        """Count the wall time of one finished task."""
        wall = row.get("cost", {}).get("wall_s")
        if isinstance(wall, float) and math.isfinite(wall):
            self._seconds += wall
            self._count += 1

    def __call__(self, remaining: int) -> int:
        if not self._count:
            return 1
        mean = max(self._seconds / self._count, 1e-6)
        share = math.ceil(remaining / (2 * self.workers))
        return max(1, min(int(CHUNK_S / mean), share, MAX_CHUNK))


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
    #: Rows with status failed (counted as they come: the progress bar asks per result).
    failed: int = 0

    def add(self, index: int, row: dict) -> None:
        """Record the row of task ``index`` (replacing none: each task has one)."""
        self.rows[index] = row
        self.failed += row["status"] == Status.FAILED


def run_sweep(tasks: list[Task], folder: Path, executor: Executor, *, force: bool = False,
              progress: bool = True, plan: SweepPlan | None = None,
              summary_only: bool = False, store: bool = False) -> SweepOutcome:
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
    summary_only : bool
        Write no file per task: the rows go to the folder's journal (:mod:`.journal`,
        what a re-run resumes from) and to the summary.
    store : bool
        Write no file per task: each chunk's trajectories go to a part, combined at the
        end into ``DIR/trajectories.h5`` (:mod:`.store`; the parts are what a re-run
        resumes from). Run tasks only; not with ``summary_only``.

    Raises
    ------
    UsageError
        The folder cannot be created or is locked by another sweep; ``store`` with
        ``summary_only`` or with equilibria tasks.
    """
    folder = Path(folder)
    if store and summary_only:
        raise UsageError("--store and --summary-only exclude each other (the store keeps "
                         "the trajectories, --summary-only none)")
    if store and any(t.kind != "run" for t in tasks):
        raise UsageError("--store keeps the trajectories of run tasks; equilibria tasks "
                         "have none (leave --store out)")
    if executor.local:
        # Local workers import the user's main script again: refuse, before the folder is
        # made and any worker starts, a script whose sweep would then run again in each.
        refuse_in_reimport()
        refuse_unguarded_main()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create {folder}: {exc.strerror or exc}") from None
    started = time.perf_counter()
    wall_started = time.time() - MTIME_MARGIN_S
    store_note = ""
    with folder_lock(folder):
        if executor.local:
            remove_temporaries(folder)  # left by a killed earlier sweep (we hold the lock)
            remove_part_temporaries(folder)
        if store and force:
            remove_parts(folder)
        if not force and not store:
            adopt_moved_results(folder, tasks)
        tally, pending = _resume(folder, tasks, force, summary_only, store)
        if plan is not None and plan.random:
            save_seed(folder, plan.seed)
        journal = Journal(folder, fresh=force) if summary_only and pending else None
        try:
            interrupted = _dispatch(pending, folder, executor, tally,
                                    Progress(len(tasks), progress), journal, store)
        finally:
            if journal is not None:
                with ignored():
                    journal.close()
        # A second Ctrl-C must not lose the record of what finished.
        with ignored():
            if executor.local:
                remove_temporaries(folder)
                remove_part_temporaries(folder)
            if store:
                _list_stored(folder, tasks, tally)
            else:
                _list_published(folder, tasks, tally, wall_started)
            ordered = [tally.rows[i] for i in sorted(tally.rows)]
            counts = Counter(r["status"] for r in ordered)
            counts["resumed"] = tally.resumed
            counts["not run"] = len(tasks) - len(ordered)
            write_summary(folder, ordered, tasks, plan, executor.describe(),
                          complete=interrupted is None and not counts["not run"])
            if store:  # after the summary: the record of what finished comes first
                store_note = _combine(folder, tasks)
    return SweepOutcome(
        folder=folder, rows=ordered, counts=dict(counts), n_tasks=len(tasks),
        elapsed_s=time.perf_counter() - started, executor=executor.describe(),
        exit_code=_exit_code(interrupted, counts) or (
            EXIT_NUMERICAL if store and store_note.startswith("not written") else EXIT_OK),
        interrupted=interrupted.signal_name if interrupted else None,
        executed=tally.executed,
        # After an interrupt the tasks of stopped workers are not lost: they were stopped.
        lost=len(tally.lost - tally.rows.keys()) if interrupted is None else 0,
        seed=plan.seed if plan is not None and plan.random else None,
        seed_origin=plan.seed_origin if plan is not None else "",
        unwritten=sorted(tally.unwritten, key=lambda r: r["index"]),
        summary_only=summary_only, store=store_note)


def _resume(folder: Path, tasks: list[Task], force: bool, summary_only: bool,
            store: bool = False) -> tuple[_Tally, list[Task]]:
    """The rows of tasks already computed (their file, or in a summary-only sweep their
    row in the journal, in a store sweep their row in a whole part, carries the task's
    input hash) and the tasks still to run. A wall-time budget stop (``retryable``) is
    computed again."""
    tally = _Tally()
    pending = []
    if store:
        done = {} if force else read_done(folder)
        for task in tasks:
            row = done.get(task.input_hash)
            if row is not None and not row.get("retryable"):
                tally.add(task.index, {**row, **place(task, STORE_NAME), "resumed": True})
                tally.resumed += 1
            else:
                pending.append(task)
        return tally, pending
    names = set() if force else set(os.listdir(folder))
    journal = read_journal(folder) if summary_only and not force else {}
    for task in tasks:
        found = read_result_row(folder / task.file_name) if task.file_name in names \
            else None
        file = None
        if found is None or found[0] != task.input_hash:
            row = journal.get(task.input_hash)
            found, file = ((task.input_hash, row), "") if row is not None else (None, None)
        if found is not None and found[0] == task.input_hash and not found[1].get(
                "retryable"):
            tally.add(task.index, {**found[1], **place(task, file), "resumed": True})
            tally.resumed += 1
        else:
            pending.append(task)
    return tally, pending


def _dispatch(pending: list[Task], folder: Path, executor: Executor, tally: _Tally,
              display: Progress, journal: Journal | None, store: bool = False
              ) -> Interrupted | None:
    """Run ``pending`` on ``executor``, counting each result as it arrives (and keeping
    its row in ``journal``, a summary-only sweep's record; in a store sweep each chunk
    publishes its part before its rows arrive); return the interrupt that stopped it, if
    one did."""
    try:
        with raising(), executor if pending else contextlib.nullcontext():
            # After connecting (a wrong --scheduler fails first) and while a LocalCluster
            # starts; before any task is submitted.
            if pending:
                warm_compiled_cache(pending)
            sizes = ChunkSizes(executor.workers)  # a remote cluster's, once connected
            # Task files unless the rows go to a journal (a summary-only sweep).
            results = executor.imap_unordered(
                execute_task, pending, str(folder), journal is None and not store, store,
                chunksize=sizes, finish=finish_chunk if store else None) if pending else ()
            display(len(tally.rows), 0, force=True)
            for position, row, error in results:
                if _count(pending[position], row, error, tally):
                    sizes.observe(row)
                    if journal is not None and not row.get("unpublished") and \
                            row["status"] != Status.INTERRUPTED:
                        journal.append(row)
                    display(len(tally.rows), tally.failed)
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
        row["unpublished"] = True  # not a result: a re-run computes it
    if row.get("not_run"):
        tally.unwritten.append(row)  # no row: a re-run computes it
        return False
    if row["status"] != Status.INTERRUPTED:
        tally.add(task.index, {**row, "resumed": False})
        tally.executed += 1
    return True


def _list_published(folder: Path, tasks: list[Task], tally: _Tally,
                    wall_started: float) -> None:
    """Tasks that finished while the driver was stopping, or whose worker died after
    publishing its file (their row never arrived), are results like any other: list them
    (a task found here was not lost)."""
    names = set(os.listdir(folder))
    for task in tasks:
        if task.index in tally.rows or task.file_name not in names:
            continue
        path = folder / task.file_name
        found = read_result_row(path)
        if found is not None and found[0] == task.input_hash:
            fresh = path.stat().st_mtime >= wall_started
            tally.add(task.index, {**found[1], **place(task), "resumed": not fresh})
            tally.executed += fresh
            tally.resumed += not fresh


def _list_stored(folder: Path, tasks: list[Task], tally: _Tally) -> None:
    """Tasks whose part was published while the driver was stopping (a Dask chunk that
    finished after the cancel) are results like any other: list them."""
    missing = [t for t in tasks if t.index not in tally.rows]
    if not missing:
        return
    done = read_done(folder)
    for task in missing:
        row = done.get(task.input_hash)
        if row is not None:
            tally.add(task.index, {**row, **place(task, STORE_NAME), "resumed": False})
            tally.executed += 1


def _combine(folder: Path, tasks: list[Task]) -> str:
    """Combine the parts into the store; one line for the table: where, how many tasks
    (or why it was not written)."""
    try:
        count = combine_store(folder, tasks)
    except UsageError as exc:
        return f"not written: {exc}"
    return f"{folder / STORE_NAME} ({count} of {len(tasks)} tasks)"


def _exit_code(interrupted: Interrupted | None, counts: Counter) -> int:
    if interrupted is not None:
        return interrupted.exit_code
    if counts.get(Status.FAILED) or counts["not run"]:
        return EXIT_NUMERICAL
    return EXIT_OK
