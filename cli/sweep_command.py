"""`cdyn sweep` and `cdyn batch`: the command-line faces of
:func:`cdyn.engine.api.sweeping.sweep` and :func:`cdyn.engine.api.sweeping.batch`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from cdyn.cli.common import (
    ForceOpt,
    QuietOpt,
    SchedulerOpt,
    SetOpt,
    SpecArg,
    WorkersOpt,
    option_annotation,
    parse_sets,
    warn,
)
from cdyn.engine.contract.run_options import RUN_OPTIONS

#: `--t-end` is the run option (its record's flag, type and check), for every task.
TEndOpt = option_annotation(RUN_OPTIONS["t_end"], "Final time of every run.")


def _finish(outcome) -> None:
    """Print the status table; exit with the sweep's code."""
    from cdyn.engine.batch.report import status_table

    typer.echo(status_table(outcome))
    if outcome.exit_code:
        raise typer.Exit(outcome.exit_code)


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``sweep`` and ``batch`` commands to ``app``; ``handle_errors`` maps errors
    to exit codes."""

    @app.command()
    def sweep(
        spec_path: SpecArg,
        grid: Annotated[list[str] | None, typer.Option(
            "--grid", help="Parameter axis NAME=START:STOP:NUM or NAME=v1,v2,... "
            "(repeatable; the tasks are the product of the axes).", show_default=False)]
        = None,
        random: Annotated[list[str] | None, typer.Option(
            "--random", help="Random parameter NAME=uniform(a,b) | normal(mu,sigma) | "
            "loguniform(a,b) (repeatable; needs --samples).", show_default=False)] = None,
        initial: Annotated[list[str] | None, typer.Option(
            "--initial", help="Initial value q.X=... or q_dot.X=... (an axis or a "
            "distribution; a leading + adds it to the spec's value, e.g. "
            "q.x=+normal(0,1e-3)).", show_default=False)] = None,
        samples: Annotated[int | None, typer.Option(help="Draws of the random variables.")]
        = None,
        seed: Annotated[int | None, typer.Option(help="Seed of the random draws.")] = None,
        task: Annotated[str | None, typer.Option(
            "--task", help="run (default) or equilibria.")] = None,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Sweep folder (default outputs/<spec name>-sweep).")]
        = None,
        workers: WorkersOpt = None,
        scheduler: SchedulerOpt = None,
        force: ForceOpt = False,
        set_: SetOpt = None,
        t_end: TEndOpt = None,
        summary_only: Annotated[bool, typer.Option(
            "--summary-only", help="Write no result file per task, only the summary (rows "
            "kept as they arrive in summary-rows.jsonl, which a re-run resumes from).")]
        = False,
        store: Annotated[bool, typer.Option(
            "--store", help="Keep every task's trajectory in one store, "
            "DIR/trajectories.h5 (a task dimension, the swept inputs as coordinates; "
            "xarray opens it), written a chunk of tasks at a time, instead of one result "
            "file per task.")] = False,
        quiet: QuietOpt = False,
    ) -> None:
        """Run a spec over a grid / random sample of parameters or initial data, in
        parallel."""
        outcome = None
        with handle_errors():
            from cdyn.engine.api.sweeping import sweep as run_sweep

            outcome = run_sweep(spec_path, grid=grid, random=random, initial=initial,
                                samples=samples, seed=seed, task=task, output=output,
                                workers=workers, scheduler=scheduler, force=force,
                                overrides=parse_sets(set_), t_end=t_end, progress=not quiet,
                                warn=warn, summary_only=summary_only,
                                store=store).outcome
        _finish(outcome)

    @app.command()
    def batch(
        spec_paths: Annotated[list[Path], typer.Argument(help="The specs to run.",
                                                         show_default=False)],
        output: Annotated[Path, typer.Option("-o", "--output", help="Result folder.",
                                             show_default=False)],
        task: Annotated[str, typer.Option("--task", help="run or equilibria.")] = "run",
        workers: WorkersOpt = None,
        scheduler: SchedulerOpt = None,
        force: ForceOpt = False,
        set_: SetOpt = None,
        quiet: QuietOpt = False,
    ) -> None:
        """Run a list of specs in parallel, one result file each, with a summary."""
        outcome = None
        with handle_errors():
            from cdyn.engine.api.sweeping import batch as run_batch

            outcome = run_batch(spec_paths, output, task=task, workers=workers,
                                scheduler=scheduler, force=force,
                                overrides=parse_sets(set_), progress=not quiet,
                                warn=warn).outcome
        _finish(outcome)
