"""The `cdyn` command line: the application, its error handler and the registration of
the commands. Only ``cli/`` imports typer; each command lives in ``cli/<name>_command.py``
and calls one function of the Python API (``engine/api/``).

Domain errors become exit codes in one place (:func:`_handle_errors`):
0 success, 2 bad input (spec, flags, files), 3 numerical failure, 130 interrupted,
1 internal error. Errors print one line per problem on stderr; ``--debug`` adds the
traceback. Engine modules are imported inside the commands so that ``cdyn --help``
stays fast.
"""

from __future__ import annotations

import contextlib
import sys
import traceback
from typing import Annotated

import typer

from cdyn.cli import (
    animate_command,
    cache_command,
    check_command,
    continue_command,
    equilibria_command,
    fit_command,
    modes_command,
    plot_command,
    run_command,
    sweep_command,
    workprecision_command,
)

# Exit codes are defined once, with the errors that carry them (errors.py imports nothing).
from cdyn.engine.errors import EXIT_INTERNAL, EXIT_SIGINT

app = typer.Typer(
    name="cdyn",
    help="Batch simulator for constrained mechanical systems (Udwadia-Kalaba explicit "
    "equation of motion).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help: rendering it with rich imports ~75 ms of modules (rich, markdown-it),
    # which doubled `cdyn --help` on a loaded machine (0.41 s against 0.22 s).
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_state = {"debug": False}


def _version_callback(value: bool) -> None:
    if value:
        from cdyn.engine import __version__

        typer.echo(f"cdyn {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks on errors.")] = False,
    version: Annotated[bool, typer.Option("--version", callback=_version_callback,
                                          is_eager=True, help="Print the version.")] = False,
) -> None:
    _state["debug"] = debug


@contextlib.contextmanager
def _handle_errors():
    """Map domain errors to exit codes; nothing else prints errors."""
    from cdyn.engine.errors import CdynError
    from cdyn.engine.interrupts import Interrupted

    try:
        yield
    except CdynError as exc:
        for line in exc.lines():
            typer.echo(line, err=True)
        if _state["debug"]:
            traceback.print_exc()
        raise typer.Exit(exc.exit_code) from None
    except Interrupted as exc:  # printed as the error lines it was before (error: ...)
        for line in exc.lines():
            typer.echo(f"error: {line}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_SIGINT) from None
    except typer.Exit:
        raise
    except Exception as exc:  # an internal error: say so plainly, never a bare traceback
        typer.echo(f"internal error: {type(exc).__name__}: {exc} (run with --debug for the "
                   "traceback; please report it)", err=True)
        if _state["debug"]:
            traceback.print_exc()
        raise typer.Exit(EXIT_INTERNAL) from None


# One module per command (cli/<name>_command.py), each the face of an engine/api/
# function; they import nothing of this module and get its error handler here.
for _command in (check_command, run_command, equilibria_command, modes_command,
                 continue_command, workprecision_command, plot_command, animate_command,
                 cache_command, sweep_command, fit_command):
    _command.register(app, _handle_errors)


def _register_only_invoked(argv: list[str]) -> None:
    """Keep only the command that ``argv`` names on ``app``, when it names one.

    Typer converts every registered command (signatures, type hints) before parsing:
    20-25 ms of each `cdyn run` for the ten commands it does not use (click's remedy:
    lazily loaded subcommands). The top-level options take no value, so the first
    non-option argument is the command; without one, or with an unknown name (click's
    "No such command" lists them all), every command stays registered."""
    name = next((arg for arg in argv if not arg.startswith("-")), None)
    if name is None or any(arg in ("-h", "--help") for arg in argv[:argv.index(name)]):
        return
    commands = [info for info in app.registered_commands
                if (info.name or info.callback.__name__.lower().replace("_", "-")) == name]
    groups = [info for info in app.registered_groups if info.name == name]
    if commands or groups:
        app.registered_commands[:] = commands
        app.registered_groups[:] = groups


def main() -> None:
    """Console-script entry point."""
    # restored afterwards: a caller may run main() again in the same process
    registered = list(app.registered_commands), list(app.registered_groups)
    _register_only_invoked(sys.argv[1:])
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(EXIT_SIGINT)
    finally:
        app.registered_commands[:], app.registered_groups[:] = registered


if __name__ == "__main__":
    main()
