"""``cdyn.fit``: a spec's parameters fitted to measurements (``cdyn fit``).

Reads the data (:mod:`cdyn.engine.fit.data`), derives the model once and fits
(:mod:`cdyn.engine.fit.estimate`); optionally writes the run of the estimates with the
data and fit beside it (``output``: a run result with the group ``fit``) and the fitted
spec (``write_spec``).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from cdyn.engine.api.loading import OverrideValue, SpecLike, WarnFn, as_spec
from cdyn.engine.contract.run_options import split_names
from cdyn.engine.errors import UsageError

if TYPE_CHECKING:
    from cdyn.engine.fit.estimate import FitOutcome


def fit(spec: SpecLike, data: str | os.PathLike, free: str | list[str], *,
        sigma: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None, starts: int = 1,
        output: str | os.PathLike | None = None,
        write_spec: str | os.PathLike | None = None,
        overrides: Mapping[str, OverrideValue] | None = None,
        warn: WarnFn | None = None) -> FitOutcome:
    """Fit the parameters ``free`` of ``spec`` to the measurements in ``data``.

    Parameters
    ----------
    data : path
        A CSV file (``t`` and columns named after coordinates, ``x_dot`` velocities,
        invariants or definitions; empty cells are missing values) or a run result.
    free : str or list of str
        The fitted parameters (``"c,k"`` or ``["c", "k"]``), started at the spec's values.
    sigma : mapping, optional
        Noise level by column; the others are estimated from the residuals.
    bounds : mapping, optional
        (lower, upper) by free parameter.
    starts : int
        Starts of the optimiser (the spec's values, then seeded draws), run one after
        the other; the best is kept.
    output : path, optional
        Write the run of the estimates (``cdyn run`` layout) with the group ``fit`` (data,
        fit, residuals, estimates): ``cdyn plot FIT.h5`` draws them.
    write_spec : path, optional
        Write the spec with the estimates as parameter values.

    Returns
    -------
    FitOutcome
        Estimates, standard errors (None: not identifiable), correlation, residual RMS
        per column, identifiability, convergence; ``as_json()`` is ``cdyn fit --json``.

    Raises
    ------
    SpecError, UsageError
        A bad spec, data file (the column and row named) or option (exit 2).
    NumericalError
        A run of the fit failed (exit 3).
    """
    from cdyn.engine.fit.data import read_measurements
    from cdyn.engine.fit.estimate import fit as estimate
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    spec = as_spec(spec, overrides, warn)
    names = list(split_names(free)) if free else []
    for path, flag in ((output, "-o"), (write_spec, "--write-spec")):
        if path is not None and Path(path).resolve() == Path(spec.source).resolve():
            raise UsageError(f"{flag}: {path} is the spec itself; choose another file")
    measurements = read_measurements(Path(data), spec)
    model = LambdifiedModel(ConstrainedSystem(spec))
    outcome = estimate(spec, model, measurements, names, dict(sigma or {}),
                       {k: (float(a), float(b)) for k, (a, b) in (bounds or {}).items()},
                       int(starts))
    if output is not None:
        _write_fit(spec, model, outcome, Path(output))
    if write_spec is not None:
        from cdyn.engine.fit.spec_writer import fitted_spec_text
        from cdyn.engine.io.hdf5 import write_text_atomic

        write_text_atomic(Path(write_spec), fitted_spec_text(
            spec.text, spec.source, outcome.estimates, outcome.standard_errors))
    return outcome


def _write_fit(spec, model, outcome: FitOutcome, output: Path) -> None:
    """The run of the estimates at the spec's samples, with the group ``fit``."""
    import numpy as np

    from cdyn.engine.io.fit_file import publish_fit
    from cdyn.engine.numeric.parameter_chain import ParameterChain
    from cdyn.engine.run.simulate import run

    # the estimates, and the parameters written as expressions of them re-evaluated
    p = ParameterChain(spec, model.parameter_names).with_values(model.p, outcome.estimates)
    changed = {k: float(v) for k, v, old in zip(model.parameter_names, p, model.p,
                                                strict=True) if v != old}
    fitted = dataclasses.replace(spec, parameter_values={**spec.parameter_values,
                                                         **changed})
    model.p = p
    stage = output.with_name(f".{output.name}.fit-stage")
    try:
        run(fitted, stage, progress=False, model=model, command_line=None)
        se = [np.nan if outcome.standard_errors[k] is None else outcome.standard_errors[k]
              for k in outcome.free]
        publish_fit(stage, output, {
            "t": outcome.t, "columns": outcome.columns, "data": outcome.data,
            "fitted": outcome.fitted, "free": outcome.free,
            "estimates": [outcome.estimates[k] for k in outcome.free],
            "standard_errors": se}, {**outcome.as_json(), "condition": outcome.condition,
                                     "sigma": outcome.sigma,
                                     "sigma_estimated": outcome.sigma_estimated,
                                     "combination": outcome.combination})
    finally:
        if stage.exists():
            stage.unlink()
