"""`cdyn run`: the command-line face of :func:`cdyn.engine.api.running.run`.

The run options (``--method``, ``--rtol``, ... ``--resume``) are not declared here: the
command's signature is built from the records of :mod:`cdyn.engine.contract.run_options`
(typer reads ``__signature__``), and their values go to the API unchanged, which checks
them once (a bad one is printed with its flag by ``OptionError.lines``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from cdyn.cli.common import SetOpt, SpecArg, option_parameter, parameter, parse_sets, warn
from cdyn.engine.contract.run_options import RUN_OPTIONS

OutputOpt = Annotated[Path | None, typer.Option(
    "-o", "--output", help="Result file (default outputs/<spec name>.h5).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress, no summary.")]


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``run`` command to ``app``; ``handle_errors`` maps errors to exit codes."""

    def run(spec_path, output, set_, json_, quiet, **options) -> None:
        """Integrate a spec from consistent initial data and write an HDF5 result."""
        code = 0
        with handle_errors():
            from cdyn.engine.api.running import run as run_spec

            # Warm when this input ran before on the compiled backend (engine/run/warm.py).
            result = run_spec(spec_path, output=output if output is not None else True,
                              overrides=parse_sets(set_), progress=not quiet, warn=warn,
                              **options)
            if json_:
                import json

                typer.echo(json.dumps(result.summary, indent=2, default=float))
            elif not quiet or result.status != "ok":
                typer.echo(run_summary(result))
            code = result.exit_code
        if code:
            raise typer.Exit(code)

    # The order of `cdyn run --help`: the spec, -o, --set, the run options (in the
    # records' order), then what is printed.
    run.__signature__ = inspect.Signature([
        parameter("spec_path", SpecArg), parameter("output", OutputOpt, None),
        parameter("set_", SetOpt, None), *(option_parameter(o) for o in RUN_OPTIONS.values()),
        parameter("json_", JsonOpt, False), parameter("quiet", QuietOpt, False)])
    app.command()(run)


def run_summary(result) -> str:
    """The text ``cdyn run`` prints: status, output, solver, timings, metrics, notes."""
    s = result.summary
    solver = s["solver"]
    lines = [f"{s['spec']}: {result.status} - {result.message}",
             f"  output       {result.output}  ({s['n_samples']} samples)",
             f"  solver       {solver['method']} / {solver['formulation']} "
             f"({solver['backend']} backend), rtol "
             f"{solver['rtol']:g}, atol {solver['atol']:g}: {solver['n_steps']} steps, "
             f"{solver['nfev']} evaluations",
             f"  time         setup {solver['setup_s']:.3f} s, integrate "
             f"{solver['integrate_s']:.3f} s, total {solver['total_s']:.3f} s"]
    mass = s.get("mass", {})
    if mass.get("defaulted"):
        lines.append("  mass         identity (the default: the spec gives no `mass`, so M = I "
                     "and every force is an acceleration)")
    events = s.get("events")
    if events is not None:
        lines.append(f"  events       {events_line(events)}")
    for key, value in s["metrics"].items():
        lines.append(f"  {key:<30} {value:.3e}")
    for item in s["initial"]["solved"]:
        lines.append(f"  initial      solved {item}")
    for note in s["initial"]["notes"]:
        lines.append(f"  note         {note}")
    for warning in s.get("warnings", ()):
        lines.append(f"  warning      {warning['message']}")
    return "\n".join(lines)


def events_line(events: dict) -> str:
    """The summary's events: the count by kind, the first and the last event."""
    kinds = ", ".join(f"{kind} {count}" for kind, count in events["by_kind"].items())
    line = f"{events['count']} ({kinds})"
    if events["count"]:
        first, last = events["first"], events["last"]
        line += f"; first '{first['name']}' at t={first['t']:.10g}"
        if events["count"] > 1:
            line += f", last '{last['name']}' ({last['kind']}) at t={last['t']:.10g}"
    return line
