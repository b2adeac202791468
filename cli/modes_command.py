"""`cdyn modes`: the command-line face of :func:`cdyn.engine.api.modes.modes`.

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
    """Add the ``modes`` command to ``app``; ``handle_errors`` maps errors to exit codes."""

    @app.command()
    def modes(
        spec_path: SpecArg,
        set_: SetOpt = None,
        at: Annotated[str | None, typer.Option(
            "--at", help="One point NAME=VALUE,... (every coordinate; an equilibrium, e.g. "
            "a point of a continuum) instead of every equilibrium.")] = None,
        json_: Annotated[bool, typer.Option("--json", help="Print the JSON document.")]
        = False,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Also write the document (.json or .h5).")] = None,
    ) -> None:
        """Modes at each equilibrium: eigenvalues of the linearisation on the constraint
        manifold, natural frequencies, damping ratios and mode shapes."""
        with handle_errors():
            import json

            from cdyn.engine.api.modes import modes as find_modes

            found = find_modes(spec_path, parse_sets(set_), at=at, output=output, warn=warn)
            if json_:
                typer.echo(json.dumps(found.document, indent=2))
            else:
                typer.echo(found.table())
