"""`cdyn fit`: the command-line face of :func:`cdyn.engine.api.fitting.fit`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from cdyn.cli.common import SetOpt, SpecArg, parse_sets, warn


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``fit`` command to ``app``; ``handle_errors`` maps errors to exit codes."""

    @app.command()
    def fit(
        spec_path: SpecArg,
        data: Annotated[Path, typer.Option(
            "--data", help="Measurements: a CSV file (t and columns named after "
            "coordinates, x_dot velocities, invariants or definitions) or a run result.",
            show_default=False)],
        free: Annotated[str, typer.Option(
            "--free", help="The fitted parameters, comma-separated (c,k).",
            show_default=False)],
        sigma: Annotated[list[str] | None, typer.Option(
            "--sigma", help="Noise level of a column, COLUMN=VALUE (repeatable); without "
            "it a column's is estimated from the residuals.")] = None,
        bound: Annotated[list[str] | None, typer.Option(
            "--bound", help="Bounds of a fitted parameter, NAME=LOW:HIGH (repeatable).")]
        = None,
        starts: Annotated[int, typer.Option(
            "--starts", help="Starts of the optimiser (the spec's values, then seeded "
            "draws), run one after the other.")] = 1,
        set_: SetOpt = None,
        json_: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")]
        = False,
        output: Annotated[Path | None, typer.Option(
            "-o", "--output", help="Write the run of the estimates with the data and the "
            "fit (cdyn plot FIT.h5 draws them).")] = None,
        write_spec: Annotated[Path | None, typer.Option(
            "--write-spec", help="Write the spec with the estimates as parameter values.")]
        = None,
    ) -> None:
        """Fit parameters of a spec to measurements (weighted least squares with the
        exact Jacobian from forward sensitivities): estimates, standard errors,
        correlations, identifiability."""
        with handle_errors():
            import json

            from cdyn.engine.api.fitting import fit as fit_spec

            found = fit_spec(spec_path, data, free, sigma=_pairs(sigma, "--sigma"),
                             bounds=_bounds(bound), starts=starts, output=output,
                             write_spec=write_spec, overrides=parse_sets(set_), warn=warn)
            if json_:
                typer.echo(json.dumps(found.as_json(), indent=2))
            else:
                typer.echo(fit_report(found))
            for line in found.warnings:
                typer.echo(f"warning: {line}", err=True)


def _pairs(values: list[str] | None, flag: str) -> dict[str, float]:
    """``NAME=NUMBER`` flags as a dict."""
    from cdyn.engine.errors import UsageError

    out = {}
    for item in values or []:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise UsageError(f"{flag}: expected NAME=NUMBER, got '{item}'")
    return out


def _bounds(values: list[str] | None) -> dict[str, tuple[float, float]]:
    """``NAME=LOW:HIGH`` flags as a dict (an empty side: unbounded)."""
    from cdyn.engine.errors import UsageError

    out = {}
    for item in values or []:
        name, sep, value = item.partition("=")
        low, colon, high = value.partition(":")
        try:
            pair = (float(low) if low.strip() else -math.inf,
                    float(high) if high.strip() else math.inf)
        except ValueError:
            colon = ""
        if not sep or not colon or not name.strip():
            raise UsageError(f"--bound: expected NAME=LOW:HIGH, got '{item}'")
        out[name.strip()] = pair
    return out


def fit_report(found) -> str:
    """The text ``cdyn fit`` prints."""
    lines = [f"fit: {'converged' if found.converged else 'NOT converged'} "
             f"({found.message}); {found.n_observations} values, {found.n_evaluations} "
             f"runs, {found.starts} start(s), {found.fit_s:.2f} s"]
    lines.append("  parameter     estimate          standard error")
    for name in found.free:
        se = found.standard_errors[name]
        lines.append(f"  {name:<12}  {found.estimates[name]:<16.10g}  "
                     f"{'not identifiable' if se is None else f'{se:.3g}'}")
    lines.append("  correlation")
    for name, row in zip(found.free, found.correlation, strict=True):
        lines.append(f"    {name:<10} " + " ".join(f"{v:+.3f}" for v in row))
    estimated = ", ".join(found.sigma_estimated)
    lines.append("  residual RMS per column (noise level used"
                 + (f"; estimated for {estimated})" if estimated else ")"))
    for column in found.columns:
        lines.append(f"    {column:<10} {found.residual_rms[column]:.4g}  (sigma "
                     f"{found.sigma[column]:.4g})")
    lines.append(f"  condition of J^T J  {found.condition:.3g}")
    lines.append("  identifiable       " + ("yes" if found.identifiable else
                                            f"NO: {found.combination}"))
    return "\n".join(lines)
