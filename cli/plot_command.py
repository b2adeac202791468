"""`cdyn plot`: the command-line face of :func:`cdyn.engine.api.figures.plot`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``plot`` command to ``app``; ``handle_errors`` maps errors to exit codes."""

    @app.command()
    def plot(
        name: Annotated[str, typer.Argument(
            help="The plot to draw (see --list), or a run result RESULT.h5 (its overview; "
            "--option view=timeseries|phase|path|residuals for the others).",
            show_default=False)] = "",
        inputs: Annotated[list[Path] | None, typer.Argument(
            help="Result files (HDF5/JSON) the plot reads; after RESULT.h5, further results "
            "overlaid.", show_default=False)] = None,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Figure to write: .png (run plots also .svg, .pdf).")]
        = None,
        option: Annotated[list[str] | None, typer.Option(
            "--option", help="KEY=VALUE passed to the plot (repeatable).")] = None,
        list_: Annotated[bool, typer.Option("--list", help="List the plots.")] = False,
    ) -> None:
        """Draw a figure from result files (never integrates)."""
        with handle_errors():
            from cdyn.engine.api.figures import plot as draw
            from cdyn.engine.api.figures import plots

            if list_ or not name:
                for key, summary in plots().items():
                    typer.echo(f"{key:<28} {summary}")
                return
            caption = draw(name, list(inputs or []), output, list(option or []))
            typer.echo(f"{output}: {caption}")
