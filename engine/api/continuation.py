"""``cdyn.continuation``: every equilibrium branch of a spec over a parameter range
(``cdyn continue``), as plain data.

:class:`Continuation` holds the document ``cdyn continue --json`` prints
(:attr:`Continuation.document`; every field is defined in
:mod:`cdyn.engine.analysis.continuation` and docs/stability.md, "Continuation") and
:meth:`Continuation.table` the text ``cdyn continue`` prints.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cdyn.engine.api.loading import OverrideValue, SpecLike, WarnFn, as_spec
from cdyn.engine.errors import UsageError
from cdyn.engine.io.output_guard import refuse_input_as_output

if TYPE_CHECKING:
    from cdyn.engine.spec.document import Spec


@dataclass
class Continuation:
    """The equilibrium branches of a spec over a parameter range.

    Attributes
    ----------
    document : dict
        ``{"parameter", "branches": [{"points": [{"p", "q", "eigenvalues", "verdict"}],
        "verdict_changes": [{"p", "q", "from", "to"}]}], "special_points": [{"kind", "p",
        "q", "frequency"}], "spec", "coordinates", "notes"}``; with ``param2`` also
        ``"parameter2"`` and ``"curves": [{"kind", "points": [{"p", "p2", "q",
        "frequency"}]}]``.
    spec : Spec
    """

    document: dict
    spec: Spec

    @property
    def branches(self) -> list[dict]:
        """One entry per branch (its points in arclength order)."""
        return self.document["branches"]

    @property
    def special_points(self) -> list[dict]:
        """The folds, branch points, Hopf and flutter points, by parameter value."""
        return self.document["special_points"]

    def table(self) -> str:
        """The text ``cdyn continue`` prints."""
        from cdyn.engine.analysis.continuation_report import format_table

        return format_table(self.document)

    def write(self, path: str | os.PathLike) -> None:
        """Write the document (``.json`` or ``.h5``)."""
        from cdyn.engine.analysis.continuation_report import write

        write(self.document, path, self.spec)


def continuation(spec: SpecLike, param: str | tuple[str, float, float],
                 overrides: Mapping[str, OverrideValue] | None = None, *,
                 param2: str | tuple[str, float, float] | None = None,
                 max_step: float | None = None, output: str | os.PathLike | None = None,
                 warn: WarnFn | None = None) -> Continuation:
    """Follow every equilibrium branch of an autonomous spec over a parameter range
    (``cdyn continue SPEC --param NAME=START:STOP``).

    Parameters
    ----------
    spec : path or Spec
    param : str or (str, float, float)
        ``"NAME=START:STOP"`` or ``(name, start, stop)``: the parameter and its range.
    overrides : mapping, optional
        Other parameter values (``--set``); only with a spec given as a path.
    param2 : str or (str, float, float), optional
        ``"NAME2=START2:STOP2"`` (``--param2``): the one-parameter run is made at
        NAME2 = START2, and each fold and Hopf point it finds is continued in (NAME,
        NAME2) up to STOP2: the document's ``curves``
        (:mod:`cdyn.engine.analysis.two_parameter`).
    max_step : float, optional
        The largest arclength step (default |STOP - START| / 200).
    output : path, optional
        Also write the document there (``-o``: ``.json`` or ``.h5``).

    Raises
    ------
    UsageError
        A bad range, an unknown or structural parameter, a time-dependent system, an
        output that is the spec.
    SpecError
        A bad spec.
    """
    from cdyn.engine.analysis.continuation import Continuation as Run
    from cdyn.engine.analysis.continuation import parse_range

    loaded = as_spec(spec, overrides, warn)
    if loaded.unilateral:
        # the branches would be those of the bilateral rows alone: a resting contact is an
        # equilibrium of an active set, which `cdyn equilibria` searches and this does not
        raise UsageError("cdyn continue: the spec has constraints.unilateral rows, which "
                         "continuation does not follow (cdyn equilibria handles them at "
                         "one parameter value)")
    name, start, stop = _range(param, "param", parse_range)
    refuse_input_as_output(output, [loaded.source], "-o")
    if param2 is not None:
        from cdyn.engine.analysis.two_parameter import two_parameter_document

        name2, start2, stop2 = _range(param2, "param2", parse_range)
        doc = two_parameter_document(loaded, name, start, stop, name2, start2, stop2,
                                     max_step)
    else:
        doc = Run(loaded, name, start, stop, max_step).run()
    doc["spec"] = loaded.name
    found = Continuation(doc, loaded)
    if output is not None:
        found.write(output)
    return found


def _range(value, argument: str, parse_range) -> tuple[str, float, float]:
    """``"NAME=START:STOP"`` or ``(name, start, stop)`` as (name, start, stop)."""
    if isinstance(value, str):
        return parse_range(value, f"--{argument.replace('_', '-')}")
    if isinstance(value, tuple | list) and len(value) == 3 and isinstance(value[0], str):
        try:
            return value[0], float(value[1]), float(value[2])
        except (TypeError, ValueError):
            pass
    raise TypeError(f"{argument}: expected 'NAME=START:STOP' or (name, start, stop), got "
                    f"{value!r}")
