"""`cdyn equilibria`: the command-line face of :func:`cdyn.engine.api.equilibria.equilibria`.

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
    """Add the ``equilibria`` command to ``app``; ``handle_errors`` maps errors to exit
    codes."""

    @app.command()
    def equilibria(
        spec_path: SpecArg,
        set_: SetOpt = None,
        json_: Annotated[bool, typer.Option("--json", help="Print the JSON document.")]
        = False,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Also write the document (.json or .h5).")] = None,
        verify: Annotated[bool, typer.Option(
            "--verify", help="Evidence by simulation beside each verdict: perturbed runs "
            "(stays near / approaches / leaves); never a proof.")] = False,
        verify_horizon: Annotated[float | None, typer.Option(
            "--verify-horizon", help="Horizon of every --verify run (default: from the "
            "linearisation; the spec's time scale in critical cases). Implies --verify.")]
        = None,
    ) -> None:
        """Find all equilibrium sets and classify their conditional stability: the Main
        Result (linearisation) and the energy theorems; the proof column names what
        decided."""
        with handle_errors():
            import json

            from cdyn.engine.api.equilibria import equilibria as find_equilibria

            found = find_equilibria(spec_path, parse_sets(set_), output=output, warn=warn,
                                    verify=verify, verify_horizon=verify_horizon)
            if json_:
                typer.echo(json.dumps(found.document, indent=2))
            else:
                typer.echo(found.table())
