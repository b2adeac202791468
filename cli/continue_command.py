"""`cdyn continue`: the command-line face of
:func:`cdyn.engine.api.continuation.continuation`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from cdyn.cli.common import SetOpt, SpecArg, parse_sets, warn


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``continue`` command to ``app``; ``handle_errors`` maps errors to exit
    codes."""

    @app.command("continue")
    def continue_(
        spec_path: SpecArg,
        param: Annotated[str, typer.Option(
            "--param", help="The parameter and its range, NAME=START:STOP.")],
        param2: Annotated[str | None, typer.Option(
            "--param2", help="A second parameter NAME2=START2:STOP2: the run is made at "
            "NAME2 = START2 and each fold and Hopf point is continued in both parameters "
            "up to STOP2.")] = None,
        set_: SetOpt = None,
        max_step: Annotated[float | None, typer.Option(
            "--max-step", help="Largest arclength step (default |STOP - START|/200).")]
        = None,
        json_: Annotated[bool, typer.Option("--json", help="Print the JSON document.")]
        = False,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Also write the document (.json or .h5).")] = None,
    ) -> None:
        """Equilibrium branches over a parameter range by pseudo-arclength continuation:
        verdicts and eigenvalues along each branch, folds, branch points, Hopf and
        flutter points located."""
        with handle_errors():
            import json

            from cdyn.engine.api.continuation import continuation

            found = continuation(spec_path, param, parse_sets(set_), param2=param2,
                                 max_step=max_step,
                                 output=output, warn=warn)
            if json_:
                typer.echo(json.dumps(found.document, indent=2))
            else:
                typer.echo(found.table())
