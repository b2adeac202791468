"""What the commands share: the spec argument, ``--set``, the sweep/batch options, the
warning printer, and the typer options made from the run option records.

Each command module (``cli/<name>_command.py``) imports this one and nothing of
``cli/main.py``, which imports them all to register them.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Annotated

import typer

from cdyn.engine.contract.run_options import RunOption

SpecArg = Annotated[Path, typer.Argument(help="The system's YAML spec.", show_default=False)]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a parameter: NAME=VALUE (repeatable).", show_default=False)]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="Worker processes (default: the number of CPUs).")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Run on Dask: 'local' (a LocalCluster of --workers processes) or a "
    "scheduler address tcp://host:8786. Needs pip install 'cdyn[dask]'.")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Recompute tasks whose result "
                                        "exists (default: resume, skipping them).")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")]


def parse_sets(values: list[str] | None) -> dict[str, str]:
    """``--set NAME=VALUE`` flags as ``{NAME: VALUE}``."""
    from cdyn.engine.errors import UsageError

    out: dict[str, str] = {}
    for item in values or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"--set: expected NAME=VALUE, got '{item}'")
        out[name.strip()] = value.strip()
    return out


def warn(warning: str) -> None:
    """Print one of a spec's warnings on stderr."""
    typer.echo(f"warning: {warning}", err=True)


def load(spec_path: Path, sets: list[str] | None):
    """The spec with its ``--set`` values (``cdyn.load``)."""
    from cdyn.engine.api.loading import load as load_spec

    return load_spec(spec_path, parse_sets(sets), warn=warn)


def option_annotation(record: RunOption, help_text: str | None = None):
    """The typer option of a run option record: its flag, help and type (optional unless
    the record has a default)."""
    kind = record.kind if record.default is not None else record.kind | None
    return Annotated[kind, typer.Option(record.flag, help=help_text or record.help)]


def option_parameter(record: RunOption, help_text: str | None = None) -> inspect.Parameter:
    """A command parameter (for a ``__signature__``) named and typed by the record."""
    return inspect.Parameter(record.name, inspect.Parameter.KEYWORD_ONLY,
                             default=record.default,
                             annotation=option_annotation(record, help_text))


def parameter(name: str, annotation, default=inspect.Parameter.empty) -> inspect.Parameter:
    """A command parameter of a ``__signature__`` that is no run option."""
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default,
                             annotation=annotation)
