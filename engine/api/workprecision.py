"""``cdyn.workprecision``: error against work (stepping time by default) for methods x
formulations x tolerances of one spec (``cdyn workprecision``).

The study's defaults, for what neither the caller nor the spec's ``workprecision:``
section gives, are here (:data:`DEFAULTS`); the default methods come from the method
records (:mod:`cdyn.engine.contract.methods`), not a list of names.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from cdyn.engine.api.loading import OverrideValue, SpecLike, WarnFn, as_spec
from cdyn.engine.contract.formulations import FORMULATION_RECORDS
from cdyn.engine.contract.methods import explicit_methods, implicit_methods
from cdyn.engine.errors import UsageError

if TYPE_CHECKING:
    from cdyn.engine.analysis.workprecision import Reference, Row

#: Largest ``reference_digits`` accepted (mpmath's Taylor integrator slows as digits grow;
#: at 100,000 digits it never finished).
MAX_REFERENCE_DIGITS = 100
#: Fewest ``reference_digits``: fewer than double precision's ~16 is no extended reference.
MIN_REFERENCE_DIGITS = 16
#: The components whose error is measured.
COMPONENTS = ("q", "q_dot", "all")


def default_methods() -> list[str]:
    """The study's methods when none are given: the first explicit and the first
    implicit method of the records (one non-stiff and one stiff solver; DOP853 and
    Radau)."""
    return [explicit_methods()[0], implicit_methods()[0]]


#: The study's defaults (key of the spec's ``workprecision:`` section -> value); the
#: tolerances and the work axis are the analysis module's (filled in by :func:`_default`).
DEFAULTS = {
    "formulations": [next(iter(FORMULATION_RECORDS))],  # standard: Eq. (5) alone
    "repeat": 1,
    "components": "q",
    "atol_ratio": 1.0,
}


@dataclass
class WorkPrecision:
    """What a work-precision study measured.

    Attributes
    ----------
    rows : list of Row
        One per method x formulation x tolerance: errors, costs, timings, drifts.
    reference : Reference
        The reference solution the errors are measured against (``reference.how``).
    """

    rows: list[Row]
    reference: Reference

    def table(self) -> str:
        """The text table ``cdyn workprecision`` prints."""
        from cdyn.engine.analysis import workprecision as wp

        return wp.table(self.rows, self.reference)

    @property
    def document(self) -> dict:
        """What ``cdyn workprecision --json`` prints: ``reference`` and ``rows``."""
        return {"reference": self.reference.how, "rows": [asdict(r) for r in self.rows]}


def _names(value: str | Sequence[str] | None) -> list[str] | None:
    """A comma list (``"DOP853,Radau"``) or a sequence of names."""
    if value is None:
        return None
    if isinstance(value, str):
        return [v.strip() for v in value.split(",") if v.strip()]
    return [str(v) for v in value]


def _check(tolerances, components, repeat, reference_digits, atol_ratio, t_end) -> None:
    """Refuse bad values before any run: each of them was an internal error, a hang or a
    wrong success."""
    from cdyn.engine.run.request import check_run_options
    from cdyn.engine.spec.analysis_sections import MAX_REPEAT, tolerance_list_problem

    check_run_options({"t_end": t_end})  # the run option's own check (finite)
    if atol_ratio is not None and not math.isfinite(atol_ratio):
        raise UsageError(f"--atol-ratio: must be a finite number, got {atol_ratio}")
    if isinstance(tolerances, str) and (problem := tolerance_list_problem(tolerances)):
        raise UsageError(f"--tolerances: {problem}")
    if components is not None and components not in COMPONENTS:
        raise UsageError(f"--components: must be q, q_dot or all, got '{components}'")
    if repeat is not None and not 1 <= repeat <= MAX_REPEAT:
        raise UsageError(f"--repeat: must be at least 1 and at most {MAX_REPEAT}, got "
                         f"{repeat}")
    if reference_digits is not None and \
            not MIN_REFERENCE_DIGITS <= reference_digits <= MAX_REFERENCE_DIGITS:
        raise UsageError(f"--reference-digits: must be between {MIN_REFERENCE_DIGITS} and "
                         f"{MAX_REFERENCE_DIGITS}, got {reference_digits}")


def workprecision(spec: SpecLike, overrides: Mapping[str, OverrideValue] | None = None, *,
                  methods: str | Sequence[str] | None = None,
                  formulations: str | Sequence[str] | None = None,
                  tolerances: str | Sequence[float] | None = None,
                  t_end: float | None = None, repeat: int | None = None,
                  work: str | None = None, samples: int | None = None,
                  components: str | None = None, atol_ratio: float | None = None,
                  output: str | os.PathLike | None = None,
                  plot: str | os.PathLike | None = None,
                  reference_digits: int | None = None,
                  warn: WarnFn | None = None) -> WorkPrecision:
    """Run a work-precision study (``cdyn workprecision``); None takes the spec's
    ``workprecision:`` value, else the default.

    Parameters
    ----------
    spec : path or Spec
    overrides : mapping, optional
        Parameter values (``--set``); only with a spec given as a path.
    methods, formulations : comma list or sequence of str, optional
        Default: :func:`default_methods`, and the standard formulation.
    tolerances : str or sequence of float, optional
        ``START:STOP:COUNT`` (log-spaced) or a comma list; default ``1e-4:1e-12:9``.
    t_end : float, optional
        Final time of every run (default: the spec's).
    repeat : int, optional
        Timed runs per point (median, spread); default 1.
    work : str, optional
        The work axis of ``plot``: stepping (default), integrate, nfev or steps.
    samples : int, optional
        Output samples of every run (2: time the steps without dense output).
    components : {"q", "q_dot", "all"}, optional
        The components whose error is measured; default q.
    atol_ratio : float, optional
        atol = rtol * ratio (default 1).
    output, plot : path, optional
        Write the HDF5 table / the plot (.png, .svg, .pdf); neither may be the spec,
        nor the two one file.
    reference_digits : int, optional
        An extended-precision reference (mpmath Taylor) with this many digits (16 to
        :data:`MAX_REFERENCE_DIGITS`; small systems).

    Raises
    ------
    SpecError, UsageError
        A bad spec or value (checked before any run).
    """
    from cdyn.engine.analysis import workprecision as wp
    from cdyn.engine.figures import workprecision as wp_figure
    from cdyn.engine.io.output_guard import refuse_input_as_output

    _check(tolerances, components, repeat, reference_digits, atol_ratio, t_end)
    wp_figure.check_flags(None if plot is None else Path(plot), work)  # before the runs
    loaded = as_spec(spec, overrides, warn)
    output = None if output is None else Path(output)
    plot = None if plot is None else Path(plot)
    # Before the study: neither file may be the spec, nor the two one file.
    refuse_input_as_output(output, [loaded.source], "-o")
    refuse_input_as_output(plot, [loaded.source, output], "--plot")
    cfg = loaded.workprecision

    def given(value, key, default):
        return value if value is not None else cfg.get(key, default)

    if tolerances is None or isinstance(tolerances, str):
        tolerance_values = wp.parse_tolerances(tolerances or cfg.get("tolerances",
                                                                     wp.DEFAULT_TOLERANCES))
    else:
        tolerance_values = [float(v) for v in tolerances]
    rows, ref = wp.study(
        loaded,
        methods=given(_names(methods), "methods", default_methods()),
        formulations=given(_names(formulations), "formulations",
                           list(DEFAULTS["formulations"])),
        tolerances=tolerance_values,
        t_end=given(t_end, "t_end", None),
        repeat=given(repeat, "repeat", DEFAULTS["repeat"]),
        which=given(components, "components", DEFAULTS["components"]),
        atol_ratio=given(atol_ratio, "atol_ratio", DEFAULTS["atol_ratio"]),
        reference_digits=reference_digits, samples=samples,
    )
    if output is not None:
        wp.write(output, rows, ref, loaded)
    if plot is not None:
        wp_figure.plot(plot, rows, ref, loaded, given(work, "work", wp.DEFAULT_WORK))
    return WorkPrecision(rows, ref)
