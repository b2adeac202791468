"""`cdyn workprecision`: the command-line face of
:func:`cdyn.engine.api.workprecision.workprecision` (which holds the study's defaults).

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from cdyn.cli.common import SetOpt, SpecArg, option_annotation, parse_sets, warn
from cdyn.engine.contract.run_options import RUN_OPTIONS

#: `--t-end` is the run option (its record's flag, type and check).
TEndOpt = option_annotation(RUN_OPTIONS["t_end"])


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``workprecision`` command to ``app``; ``handle_errors`` maps errors to exit
    codes."""

    @app.command()
    def workprecision(
        spec_path: SpecArg,
        set_: SetOpt = None,
        methods: Annotated[str | None, typer.Option(
            help="Comma-separated, e.g. DOP853,Radau.")] = None,
        formulations: Annotated[str | None, typer.Option(
            help="Comma-separated, e.g. standard,constraint-velocity.")] = None,
        tolerances: Annotated[str | None, typer.Option(
            help="START:STOP:COUNT (log-spaced) or a comma list; default 1e-4:1e-12:9.")]
        = None,
        t_end: TEndOpt = None,
        repeat: Annotated[int | None, typer.Option(
            help="Timed runs per point (median, spread).")] = None,
        work: Annotated[str | None, typer.Option(
            help="Work axis of --plot: stepping (default), integrate, nfev or steps.")]
        = None,
        samples: Annotated[int | None, typer.Option(
            help="Output samples of every run (2: time the steps without dense output).")]
        = None,
        components: Annotated[str | None, typer.Option(help="q, q_dot or all.")] = None,
        atol_ratio: Annotated[float | None, typer.Option(
            "--atol-ratio", help="atol = rtol * ratio (default 1).")] = None,
        output: Annotated[Path | None, typer.Option("-o", "--output", help="HDF5 table.")]
        = None,
        plot: Annotated[Path | None, typer.Option(
            "--plot", help="Plot: .png, .svg, .pdf.")] = None,
        json_: Annotated[bool, typer.Option("--json", help="Print rows as JSON.")] = False,
        reference_digits: Annotated[int | None, typer.Option(
            "--reference-digits", help="Extended-precision reference (mpmath Taylor) with N "
            "digits; small systems.")] = None,
    ) -> None:
        """Error against work (stepping time by default) for methods x formulations x
        tolerances."""
        with handle_errors():
            import json

            from cdyn.engine.api.workprecision import workprecision as study

            found = study(spec_path, parse_sets(set_), methods=methods,
                          formulations=formulations, tolerances=tolerances, t_end=t_end,
                          repeat=repeat, work=work, samples=samples, components=components,
                          atol_ratio=atol_ratio, output=output, plot=plot,
                          reference_digits=reference_digits, warn=warn)
            if json_:
                typer.echo(json.dumps(found.document, indent=2))
            else:
                typer.echo(found.table())
