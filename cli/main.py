"""The `cdyn` command line. The only module that imports typer.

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
from pathlib import Path
from typing import Annotated

import typer

from cdyn.cli import animate_command, cache_command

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


def _parse_sets(values: list[str] | None) -> dict[str, str]:
    from cdyn.engine.errors import UsageError

    out: dict[str, str] = {}
    for item in values or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"--set: expected NAME=VALUE, got '{item}'")
        out[name.strip()] = value.strip()
    return out


def _check_flags(*pairs: tuple[str, float | None]) -> None:
    """Refuse NaN and infinite values of numeric flags (``--t-end inf`` ran for 15 s
    and failed as a numerical error)."""
    import math

    from cdyn.engine.errors import UsageError

    for flag, value in pairs:
        if value is not None and not math.isfinite(value):
            raise UsageError(f"{flag}: must be a finite number, got {value}")


#: Largest --reference-digits accepted (mpmath's Taylor integrator slows as digits grow; at
#: 100,000 digits it never finished).
MAX_REFERENCE_DIGITS = 100


def _warn(warning: str) -> None:
    typer.echo(f"warning: {warning}", err=True)


def _load(spec_path: Path, sets: list[str] | None):
    # The commands are built on the Python API (cdyn.load, cdyn.run, ...: engine/api/).
    from cdyn.engine.api.loading import load

    return load(spec_path, _parse_sets(sets), warn=_warn)


SpecArg = Annotated[Path, typer.Argument(help="The system's YAML spec.", show_default=False)]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a parameter: NAME=VALUE (repeatable).", show_default=False)]


@app.command()
def check(spec_path: SpecArg, set_: SetOpt = None) -> None:
    """Validate a spec, derive its model and summarize it (exit 0 when valid)."""
    with _handle_errors():
        from cdyn.engine.api.loading import check as check_spec

        typer.echo(check_spec(spec_path, _parse_sets(set_), warn=_warn))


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
    with _handle_errors():
        from cdyn.engine.analysis.report import equations_report

        spec = _load(spec_path, set_)
        typer.echo(equations_report(spec, latex=latex, multipliers=multipliers,
                                    numeric=numeric))


@app.command()
def run(
    spec_path: SpecArg,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Result file (default outputs/<spec name>.h5).")] = None,
    set_: SetOpt = None,
    method: Annotated[str | None, typer.Option(
        help="DOP853, RK45, Radau, BDF, LSODA or auto.")] = None,
    rtol: Annotated[float | None, typer.Option(help="Relative tolerance.")] = None,
    atol: Annotated[float | None, typer.Option(help="Absolute tolerance.")] = None,
    t_end: Annotated[float | None, typer.Option("--t-end", help="Final time.")] = None,
    formulation: Annotated[str | None, typer.Option(
        help="auto (the default: projection for a constrained system), standard, "
        "constraint-velocity, projection or baumgarte.")] = None,
    backend: Annotated[str | None, typer.Option(
        help="auto (compiled where it applies), python or compiled.")] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress, no summary.")]
    = False,
    checkpoint_every: Annotated[float | None, typer.Option(
        "--checkpoint-every", help="Write a checkpoint (OUT.checkpoint.h5) every DT of "
        "simulated time; the integrator restarts at each boundary.")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue from the checkpoint of a killed run (same spec, "
        "options and --checkpoint-every).")] = False,
) -> None:
    """Integrate a spec from consistent initial data and write an HDF5 result."""
    code = 0
    with _handle_errors():
        from cdyn.engine.api.running import run as run_spec

        _check_flags(("--rtol", rtol), ("--atol", atol), ("--t-end", t_end))
        # Warm when this input ran before on the compiled backend (engine/run/warm.py).
        result = run_spec(spec_path, output=output if output is not None else True,
                          t_end=t_end, method=method, formulation=formulation, rtol=rtol,
                          atol=atol, backend=backend, overrides=_parse_sets(set_),
                          progress=not quiet, checkpoint_every=checkpoint_every,
                          resume=resume, warn=_warn)
        if json_:
            import json

            typer.echo(json.dumps(result.summary, indent=2, default=float))
        elif not quiet or result.status != "ok":
            typer.echo(_run_summary(result))
        code = result.exit_code
    if code:
        raise typer.Exit(code)


@app.command()
def equilibria(
    spec_path: SpecArg,
    set_: SetOpt = None,
    json_: Annotated[bool, typer.Option("--json", help="Print the JSON document.")] = False,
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
    """Find all equilibrium sets and classify their conditional stability: the Main Result
    (linearisation) and the energy theorems; the proof column names what decided."""
    with _handle_errors():
        import json

        from cdyn.engine.api.equilibria import equilibria as find_equilibria

        _check_flags(("--verify-horizon", verify_horizon))
        found = find_equilibria(spec_path, _parse_sets(set_), output=output, warn=_warn,
                                verify=verify, verify_horizon=verify_horizon)
        if json_:
            typer.echo(json.dumps(found.document, indent=2))
        else:
            typer.echo(found.table())


@app.command()
def workprecision(
    spec_path: SpecArg,
    set_: SetOpt = None,
    methods: Annotated[str | None, typer.Option(help="Comma-separated, e.g. DOP853,Radau.")]
    = None,
    formulations: Annotated[str | None, typer.Option(
        help="Comma-separated, e.g. standard,constraint-velocity.")] = None,
    tolerances: Annotated[str | None, typer.Option(
        help="START:STOP:COUNT (log-spaced) or a comma list; default 1e-4:1e-12:9.")] = None,
    t_end: Annotated[float | None, typer.Option("--t-end", help="Final time.")] = None,
    repeat: Annotated[int | None, typer.Option(help="Timed runs per point (median, spread).")]
    = None,
    work: Annotated[str | None, typer.Option(
        help="Work axis of --plot: stepping (default), integrate, nfev or steps.")] = None,
    samples: Annotated[int | None, typer.Option(
        help="Output samples of every run (2: time the steps without dense output).")]
    = None,
    components: Annotated[str | None, typer.Option(help="q, q_dot or all.")] = None,
    atol_ratio: Annotated[float | None, typer.Option(
        "--atol-ratio", help="atol = rtol * ratio (default 1).")] = None,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="HDF5 table.")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Plot: .png, .svg, .pdf.")] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print rows as JSON.")] = False,
    reference_digits: Annotated[int | None, typer.Option(
        "--reference-digits", help="Extended-precision reference (mpmath Taylor) with N "
        "digits; small systems.")] = None,
) -> None:
    """Error against work (stepping time by default) for methods x formulations x tolerances."""
    with _handle_errors():
        import json
        from dataclasses import asdict

        from cdyn.engine.analysis import workprecision as wp
        from cdyn.engine.errors import UsageError
        from cdyn.engine.figures import workprecision as wp_figure
        from cdyn.engine.io.output_guard import refuse_input_as_output
        from cdyn.engine.spec.analysis_sections import MAX_REPEAT, tolerance_list_problem

        # Bad values of each of these were an internal error, a hang or a wrong success.
        _check_flags(("--t-end", t_end), ("--atol-ratio", atol_ratio))
        if tolerances is not None and (problem := tolerance_list_problem(tolerances)):
            raise UsageError(f"--tolerances: {problem}")
        if components is not None and components not in ("q", "q_dot", "all"):
            raise UsageError(f"--components: must be q, q_dot or all, got '{components}'")
        if repeat is not None and not 1 <= repeat <= MAX_REPEAT:
            raise UsageError(f"--repeat: must be at least 1 and at most {MAX_REPEAT}, got "
                             f"{repeat}")
        if reference_digits is not None and not 16 <= reference_digits <= MAX_REFERENCE_DIGITS:
            raise UsageError(f"--reference-digits: must be between 16 and "
                             f"{MAX_REFERENCE_DIGITS}, got {reference_digits}")
        wp_figure.check_flags(plot, work)  # before the runs, not after them
        spec = _load(spec_path, set_)
        # Before the study: neither file may be the spec, nor the two one file.
        refuse_input_as_output(output, [spec.source], "-o")
        refuse_input_as_output(plot, [spec.source, output], "--plot")
        cfg = spec.workprecision

        def split(text, key, default):
            if text is not None:
                return [v.strip() for v in text.split(",") if v.strip()]
            return cfg.get(key, default)

        rows, ref = wp.study(
            spec,
            methods=split(methods, "methods", ["DOP853", "Radau"]),
            formulations=split(formulations, "formulations", ["standard"]),
            tolerances=wp.parse_tolerances(tolerances or cfg.get("tolerances",
                                                                 wp.DEFAULT_TOLERANCES)),
            t_end=t_end if t_end is not None else cfg.get("t_end"),
            repeat=repeat if repeat is not None else cfg.get("repeat", 1),
            which=components or cfg.get("components", "q"),
            atol_ratio=atol_ratio if atol_ratio is not None else cfg.get("atol_ratio", 1.0),
            reference_digits=reference_digits, samples=samples,
        )
        if output is not None:
            wp.write(output, rows, ref, spec)
        if plot is not None:
            wp_figure.plot(plot, rows, ref, spec, work or cfg.get("work", wp.DEFAULT_WORK))
        if json_:
            typer.echo(json.dumps({"reference": ref.how, "rows": [asdict(r) for r in rows]},
                                  indent=2))
        else:
            typer.echo(wp.table(rows, ref))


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
    with _handle_errors():
        from cdyn.engine.errors import UsageError
        from cdyn.engine.figures import PLOTS, RESULT_PLOTS, draw

        if list_ or not name:
            for key, fn in sorted({**PLOTS, **RESULT_PLOTS}.items()):
                typer.echo(f"{key:<28} {(fn.__doc__ or '').strip().splitlines()[0]}")
            return
        if output is None:
            raise UsageError("plot: -o OUTPUT.png is required")
        options = {}
        for item in option or []:
            key, sep, value = item.partition("=")
            if not sep:
                raise UsageError(f"--option: expected KEY=VALUE, got '{item}'")
            options[key.strip()] = value.strip()
        caption = draw(name, list(inputs or []), output, options)
        typer.echo(f"{output}: {caption}")


animate_command.register(app, _handle_errors)
cache_command.register(app, _handle_errors)


WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="Worker processes (default: the number of CPUs).")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Run on Dask: 'local' (a LocalCluster of --workers processes) or a "
    "scheduler address tcp://host:8786. Needs pip install 'cdyn[dask]'.")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Recompute tasks whose result "
                                        "exists (default: resume, skipping them).")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")]


def _sweep_finish(outcome) -> None:
    from cdyn.engine.batch.report import status_table

    typer.echo(status_table(outcome))
    if outcome.exit_code:
        raise typer.Exit(outcome.exit_code)


@app.command()
def sweep(
    spec_path: SpecArg,
    grid: Annotated[list[str] | None, typer.Option(
        "--grid", help="Parameter axis NAME=START:STOP:NUM or NAME=v1,v2,... (repeatable; "
        "the tasks are the product of the axes).", show_default=False)] = None,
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
        "-o", "--output", help="Sweep folder (default outputs/<spec name>-sweep).")] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    force: ForceOpt = False,
    set_: SetOpt = None,
    t_end: Annotated[float | None, typer.Option("--t-end", help="Final time of every run.")]
    = None,
    summary_only: Annotated[bool, typer.Option(
        "--summary-only", help="Write no result file per task, only the summary (rows "
        "kept as they arrive in summary-rows.jsonl, which a re-run resumes from).")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Run a spec over a grid / random sample of parameters or initial data, in parallel."""
    outcome = None
    with _handle_errors():
        from cdyn.engine.api.sweeping import sweep as run_sweep

        _check_flags(("--t-end", t_end))  # the run flags, once, as `cdyn run` does
        outcome = run_sweep(spec_path, grid=grid, random=random, initial=initial,
                            samples=samples, seed=seed, task=task, output=output,
                            workers=workers, scheduler=scheduler, force=force,
                            overrides=_parse_sets(set_), t_end=t_end, progress=not quiet,
                            warn=_warn, summary_only=summary_only).outcome
    _sweep_finish(outcome)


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
    with _handle_errors():
        from cdyn.engine.batch.driver import run_sweep
        from cdyn.engine.batch.executors import make_executor
        from cdyn.engine.batch.tasks import batch_tasks
        from cdyn.engine.batch.worker import worker_init
        from cdyn.engine.errors import UsageError
        from cdyn.engine.spec.sweep_syntax import TASK_KINDS

        if task not in TASK_KINDS:
            raise UsageError(f"--task: expected one of {', '.join(TASK_KINDS)}, got '{task}'")
        from cdyn.engine.io.output_guard import refuse_input_as_output

        refuse_input_as_output(output, spec_paths, "-o")
        specs = [_load(p, set_) for p in spec_paths]
        tasks = batch_tasks(specs, _parse_sets(set_), kind=task)
        outcome = run_sweep(tasks, output, make_executor(workers, scheduler, worker_init),
                            force=force, progress=not quiet)
    _sweep_finish(outcome)


def _run_summary(result) -> str:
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
    for key, value in s["metrics"].items():
        lines.append(f"  {key:<30} {value:.3e}")
    for item in s["initial"]["solved"]:
        lines.append(f"  initial      solved {item}")
    for note in s["initial"]["notes"]:
        lines.append(f"  note         {note}")
    for warning in s.get("warnings", ()):
        lines.append(f"  warning      {warning['message']}")
    return "\n".join(lines)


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
