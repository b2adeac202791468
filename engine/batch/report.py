"""What a sweep did: :class:`SweepOutcome` and the status table the CLI prints."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cdyn.engine.batch.journal import JOURNAL
from cdyn.engine.batch.plan import SEED_FILE
from cdyn.engine.batch.rows import Status, format_inputs
from cdyn.engine.batch.summary import SUMMARY_CSV, SUMMARY_H5

#: Rows of each kind listed one by one in the table (the rest are counted).
LISTED = 5


@dataclass
class SweepOutcome:
    """What :func:`cdyn.engine.batch.driver.run_sweep` did.

    Attributes
    ----------
    rows : list of dict
        One summary row per finished task, in task order.
    counts : dict of str to int
        Tasks by status, plus ``resumed`` (skipped: result already there) and ``not run``.
    exit_code : int
        EXIT_OK all ok, EXIT_NUMERICAL some task failed or did not run (a worker died),
        the signal's exit code when interrupted.
    interrupted : str or None
        The signal that stopped the sweep (``"SIGINT"``, ``"SIGTERM"``).
    lost : int
        Tasks that did not run because their worker process died (no row; a re-run
        computes them).
    unwritten : list of dict
        Rows of tasks whose result could not be written (not run).
    summary_only : bool
        No file per task was written (the rows are in the journal and the summary).
    store : str
        A store sweep's trajectory store: where and how many tasks, or why it was not
        written ("" for other sweeps).
    """

    folder: Path
    rows: list
    counts: dict
    n_tasks: int
    elapsed_s: float
    executor: str
    exit_code: int
    interrupted: str | None = None
    executed: int = 0
    lost: int = 0
    seed: int | None = None
    seed_origin: str = ""
    unwritten: list = field(default_factory=list)
    summary_only: bool = False
    store: str = ""


def status_table(outcome: SweepOutcome) -> str:
    """The final table: counts by status, where the summary is, throughput."""
    c = outcome.counts
    rate = outcome.executed / outcome.elapsed_s if outcome.elapsed_s > 0 else 0.0
    lines = [f"sweep: {outcome.n_tasks} tasks in {outcome.folder} ({outcome.executor})",
             f"  {'status':<12} {'tasks':>7}"]
    for status in (Status.OK, Status.FAILED, "not run"):
        if c.get(status) or status == Status.OK:
            lines.append(f"  {status:<12} {c.get(status, 0):>7}")
    if c.get("resumed"):
        lines.append(f"  {'(resumed)':<12} {c['resumed']:>7}   already there, not recomputed")
    if outcome.seed is not None:
        where = {"saved": f", reused from {SEED_FILE}",
                 "chosen": f", chosen now and kept in {SEED_FILE}"}.get(outcome.seed_origin, "")
        lines.append(f"  seed         {outcome.seed}{where} (a re-run on this folder draws the "
                     f"same samples; elsewhere give --seed {outcome.seed})")
    lines.append(f"  summary      {outcome.folder / SUMMARY_H5}, {SUMMARY_CSV}" + (
        f" (no task files: --summary-only; rows as they came in {JOURNAL})"
        if outcome.summary_only else ""))
    if outcome.store:
        lines.append(f"  store        {outcome.store}" + (
            "" if outcome.store.startswith("not written") else
            " (trajectories; cdyn.open_sweep opens it)"))
    lines.append(f"  time         {outcome.elapsed_s:.2f} s, {outcome.executed} executed "
                 f"({rate:.2f} tasks/s)")
    lines += _listed(outcome)
    if outcome.lost:
        lines.append(f"  lost         {outcome.lost} task(s) did not run: a worker process "
                     "died; re-run the same command to compute them")
    if outcome.interrupted:
        lines.append(f"  interrupted  by {outcome.interrupted}: finished results kept; re-run "
                     "the same command to resume")
    return "\n".join(lines)


def _listed(outcome: SweepOutcome) -> list[str]:
    """The first failed and not-run tasks, one line each."""
    lines = []
    failed = [r for r in outcome.rows if r["status"] == Status.FAILED]
    for r in failed[:LISTED]:
        lines.append(f"  failed       #{r['index']} {format_inputs(r['inputs'])}: "
                     f"{r['message']}")
    if len(failed) > LISTED:
        lines.append(f"  failed       ... and {len(failed) - LISTED} more (see {SUMMARY_CSV})")
    for r in outcome.unwritten[:LISTED]:
        lines.append(f"  not run      #{r['index']} {format_inputs(r['inputs'])}: "
                     f"{r['message']} (re-run the same command to compute it)")
    if len(outcome.unwritten) > LISTED:
        lines.append(f"  not run      ... and {len(outcome.unwritten) - LISTED} more results "
                     "could not be written")
    return lines
