"""`cdyn check` and `cdyn equations`: the command-line faces of
:func:`cdyn.engine.api.loading.check` and :func:`cdyn.engine.api.loading.equations`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import typer

from cdyn.cli.common import SetOpt, SpecArg, parse_sets, warn


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``check`` and ``equations`` commands to ``app``; ``handle_errors`` maps
    errors to exit codes."""

    @app.command()
    def check(spec_path: SpecArg, set_: SetOpt = None) -> None:
        """Validate a spec, derive its model and summarize it (exit 0 when valid)."""
        with handle_errors():
            from cdyn.engine.api.loading import check as check_spec

            typer.echo(check_spec(spec_path, parse_sets(set_), warn=warn))

    @app.command()
    def equations(
        spec_path: SpecArg,
        set_: SetOpt = None,
        latex: Annotated[bool, typer.Option("--latex", help="Print LaTeX.")] = False,
        multipliers: Annotated[bool, typer.Option(
            "--multipliers", help="Also print the Lagrange multipliers lambda.")] = False,
        numeric: Annotated[bool, typer.Option(
            "--numeric", help="Substitute the parameter values.")] = False,
    ) -> None:
        """Print the explicit equations of motion q_ddot = f(q, q_dot, t) and A q_ddot = b."""
        with handle_errors():
            from cdyn.engine.api.loading import equations as equations_text

            typer.echo(equations_text(spec_path, parse_sets(set_), latex=latex,
                                      multipliers=multipliers, numeric=numeric, warn=warn))
