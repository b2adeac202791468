"""``cdyn.modes``: the modes of every equilibrium of a spec (``cdyn modes``), as plain data.

:class:`Modes` holds the document ``cdyn modes --json`` prints (:attr:`Modes.document`;
every field is defined in :mod:`cdyn.engine.analysis.modes` and docs/stability.md, "Modes")
and :meth:`Modes.table` the text ``cdyn modes`` prints.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cdyn.engine.api.loading import OverrideValue, SpecLike, WarnFn, as_spec
from cdyn.engine.io.output_guard import refuse_input_as_output

if TYPE_CHECKING:
    from cdyn.engine.spec.document import Spec


@dataclass
class Modes:
    """The modes of a spec's equilibria.

    Attributes
    ----------
    document : dict
        ``{"spec", "coordinates", "equilibria": [{"q", "set", "set_kind", "eigenvalues",
        "modes": [{"eigenvalue", "kind", "multiplicity", "frequency", "damped_frequency",
        "damping_ratio", "shape", "phase" (complex modes), "tangency"}], "zero_roots"}],
        "notes"}``.
    spec : Spec
    """

    document: dict
    spec: Spec

    @property
    def equilibria(self) -> list[dict]:
        """One entry per equilibrium point."""
        return self.document["equilibria"]

    def table(self) -> str:
        """The text ``cdyn modes`` prints."""
        from cdyn.engine.analysis.modes_report import format_table

        return format_table(self.document)

    def write(self, path: str | os.PathLike) -> None:
        """Write the document (``.json`` or ``.h5``)."""
        from cdyn.engine.analysis.modes_report import write

        write(self.document, path, self.spec)


def modes(spec: SpecLike, overrides: Mapping[str, OverrideValue] | None = None, *,
          at: str | Mapping[str, float] | None = None,
          output: str | os.PathLike | None = None, warn: WarnFn | None = None) -> Modes:
    """The modes at every equilibrium of an autonomous spec (``cdyn modes``).

    Parameters
    ----------
    spec : path or Spec
    overrides : mapping, optional
        Parameter values (``--set``); only with a spec given as a path.
    at : str or mapping, optional
        One point (``"x1=0.5,x2=0"`` or ``{"x1": 0.5, "x2": 0}``; every coordinate) at
        which to compute the modes instead (``--at``): a point of a continuum, say. It
        must be an equilibrium.
    output : path, optional
        Also write the document there (``-o``: ``.json`` or ``.h5``).

    Raises
    ------
    SpecError
        A time-dependent system, a bad spec.
    UsageError
        A bad ``at`` or one that is not an equilibrium; an output that is the spec.
    """
    from cdyn.engine.analysis.modes_report import modes_document

    loaded = as_spec(spec, overrides, warn)
    refuse_input_as_output(output, [loaded.source], "-o")
    if isinstance(at, Mapping):
        at = ",".join(f"{k}={float(v)!r}" for k, v in at.items())
    found = Modes(modes_document(loaded, at), loaded)
    if output is not None:
        found.write(output)
    return found
