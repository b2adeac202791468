"""Loading and checking a spec from Python: :func:`load`, :func:`check`, override values.

The command line's ``--set NAME=VALUE`` becomes ``overrides={"NAME": value}`` here; a
number is passed on as its shortest exact text (``repr``), so ``{"k": 0.1}`` means what
``--set k=0.1`` means. A spec's warnings go to a ``warn`` callable when one is given
(the CLI prints them) and otherwise to Python's :mod:`warnings` as :class:`SpecWarning`,
so a notebook shows them.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Union

from cdyn.engine.errors import UsageError

if TYPE_CHECKING:
    from cdyn.engine.spec.document import Spec

#: What an override value may be: an expression text (``"pi/6"``) or a number.
OverrideValue = str | int | float
#: A spec given as a path or as an already loaded :class:`Spec`.
# (Union: Spec is imported for type checkers only, so it is named by a string here)
SpecLike = Union["Spec", str, os.PathLike]  # noqa: UP007
#: Called with each complete warning line of a spec.
WarnFn = Callable[[str], None]


class SpecWarning(UserWarning):
    """A spec was accepted with a change or a caveat the user should see (for example a
    "nonholonomic" constraint without velocities, treated as holonomic)."""


def override_strings(overrides: Mapping[str, OverrideValue] | None) -> dict[str, str]:
    """``{name: value}`` as the spec layer's ``{name: expression text}``.

    Raises
    ------
    TypeError
        ``overrides`` is not a mapping (``overrides="k=2"``).
    UsageError
        A name that is not a non-empty string, or a value that is neither text nor a
        number (bool is refused: ``True`` is not a parameter value).
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise TypeError(f"overrides: expected a mapping of parameter names to values, e.g. "
                        f"{{'k': 2}}, got {type(overrides).__name__} {overrides!r:.60}")
    out: dict[str, str] = {}
    for name, value in (overrides or {}).items():
        if not isinstance(name, str) or not name.strip():
            raise UsageError(f"overrides: expected parameter names, got {name!r}")
        if isinstance(value, bool) or not isinstance(value, str | int | float):
            raise UsageError(f"overrides: {name}: expected a number or an expression text, "
                             f"got {type(value).__name__}")
        text = value.strip() if isinstance(value, str) else repr(value)
        if not text:
            raise UsageError(f"overrides: {name}: empty value")
        out[name.strip()] = text
    return out


def python_warning(line: str) -> None:
    # stacklevel 4: the user's call of cdyn.load / cdyn.run, through as_spec and emit.
    warnings.warn(line, SpecWarning, stacklevel=4)


def emit_warnings(lines, warn: WarnFn | None) -> None:
    """Hand each warning line to ``warn`` (default: :class:`SpecWarning`)."""
    for line in lines:
        (warn or python_warning)(line)


def load(path: str | os.PathLike, overrides: Mapping[str, OverrideValue] | None = None, *,
         warn: WarnFn | None = None) -> Spec:
    """Read, validate and parse a spec file (what every ``cdyn`` command does first).

    Parameters
    ----------
    path : str or path-like
        The YAML spec.
    overrides : mapping of str to str or number, optional
        Parameter values replacing the spec's (``--set NAME=VALUE``); a text value is an
        expression of the other parameters (``"2*pi"``).
    warn : callable, optional
        Receives each warning line; default: Python's :mod:`warnings` (:class:`SpecWarning`).

    Returns
    -------
    Spec
        The validated spec (``spec.coordinates``, ``spec.parameter_values``,
        ``spec.simulate``, ...), the object every command works on.

    Raises
    ------
    SpecError
        Every problem of the file, each with its field and YAML line (``str(exc)``).
    """
    from cdyn.engine.spec.document import load_spec

    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"path: expected a spec file's path (str or os.PathLike), got "
                        f"{type(path).__name__}")
    spec = load_spec(Path(path), override_strings(overrides))
    emit_warnings(spec.warnings, warn)
    return spec


def check_spec_argument(spec) -> None:
    """Refuse a ``spec`` argument that is neither a path nor a loaded Spec, naming it
    (``cdyn.run(123)`` and ``cdyn.check(dict)`` raised AttributeError from deep inside).

    Raises
    ------
    TypeError
    """
    if isinstance(spec, str | os.PathLike):
        return
    from cdyn.engine.spec.document import Spec

    if not isinstance(spec, Spec):
        shown = spec.__name__ if isinstance(spec, type) else f"{type(spec).__name__}"
        raise TypeError(f"spec: expected a spec file's path (str or os.PathLike) or a Spec "
                        f"from cdyn.load(path), got {shown}")


def as_spec(spec: SpecLike, overrides: Mapping[str, OverrideValue] | None = None,
            warn: WarnFn | None = None) -> Spec:
    """``spec`` as a :class:`Spec`: a path is loaded (with ``overrides``); a loaded Spec is
    returned as it is.

    Raises
    ------
    TypeError
        ``spec`` is neither (:func:`check_spec_argument`), or ``overrides`` is not a
        mapping.
    UsageError
        ``overrides`` with an already loaded Spec: its values were fixed when it was
        loaded (pass them to :func:`load`).
    """
    check_spec_argument(spec)
    if isinstance(spec, str | os.PathLike):
        return load(spec, overrides, warn=warn)
    if overrides:
        raise UsageError("overrides: this spec is already loaded; pass the overrides to "
                         "cdyn.load(path, overrides) instead")
    return spec


def check(spec: SpecLike, overrides: Mapping[str, OverrideValue] | None = None, *,
          warn: WarnFn | None = None) -> str:
    """``cdyn check``: validate the spec, derive its model, solve or check the initial
    data, and return the summary text (sizes n, h, u, m, autonomy, rank of A, residuals).

    Raises
    ------
    SpecError
        Bad spec or initial data that cannot be made consistent.
    """
    from cdyn.engine.analysis.report import check_report

    return check_report(as_spec(spec, overrides, warn))


def equations(spec: SpecLike, overrides: Mapping[str, OverrideValue] | None = None, *,
              latex: bool = False, multipliers: bool = False, numeric: bool = False,
              warn: WarnFn | None = None) -> str:
    """``cdyn equations``: the explicit equations of motion q_ddot = f(q, q_dot, t) and
    A q_ddot = b, as text.

    Parameters
    ----------
    latex : bool
        LaTeX instead of plain text (``--latex``).
    multipliers : bool
        Also the Lagrange multipliers lambda (``--multipliers``).
    numeric : bool
        With the parameter values substituted (``--numeric``).

    Raises
    ------
    SpecError
        A bad spec.
    """
    from cdyn.engine.analysis.report import equations_report

    return equations_report(as_spec(spec, overrides, warn), latex=latex,
                            multipliers=multipliers, numeric=numeric)
