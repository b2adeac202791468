"""``cdyn.equilibria``: every equilibrium set of a spec with its conditional-stability
verdict (the paper's Main Result and the Lagrange-Dirichlet test), as plain data.

:class:`Equilibria` holds the document ``cdyn equilibria --json`` prints
(:attr:`Equilibria.document`, see docs/results-format.md) and one :class:`EquilibriumSet`
per set; :meth:`Equilibria.table` is the text ``cdyn equilibria`` prints. The verdicts
are the four strings of :mod:`cdyn.engine.analysis.verdicts` (see docs/stability.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from cdyn.engine.api.loading import OverrideValue, SpecLike, WarnFn, as_spec
from cdyn.engine.io.output_guard import refuse_input_as_output

if TYPE_CHECKING:
    from cdyn.engine.spec.document import Spec


@dataclass(frozen=True)
class EquilibriumSet:
    """One equilibrium set (a point, line, curve, circle or surface of q with q_dot = 0).

    Attributes
    ----------
    kind : {"isolated", "continuum"}
    dimension : int
        0 for a point, 1 for a line or curve, ...
    point : dict of str to float or None
        The coordinates of an isolated point (None for a continuum).
    equations : list of str
        The equations defining the set (each ``... = 0``).
    verdict : str
        One of the four verdicts of docs/stability.md.
    proof : str
        What decided the verdict: the linearisation (the Main Result) or an energy theorem
        such as Lagrange-Dirichlet ("" when the document has no proof field).
    reason : str
        Why, in words (the Main Result's hypotheses, the Lagrange-Dirichlet test).
    characteristic_polynomial : str
    zero_roots : int
        Zero roots of the characteristic polynomial (the dimension the Main Result needs).
    regions : list of dict
        Parameter intervals of a continuum with their own verdict (``parameter``,
        ``from``, ``to``, ``verdict``; None is an open end).
    lagrange_dirichlet : dict
        The Lagrange-Dirichlet test as data (``hypotheses_met``, ``conclusion``, ...).
    entry : dict
        The set's whole entry of the document (also ``parameters``, ``parametrization``).
    """

    kind: str
    dimension: int
    point: dict[str, float] | None
    equations: list[str]
    verdict: str
    reason: str
    characteristic_polynomial: str
    zero_roots: int
    regions: list[dict] = field(default_factory=list)
    lagrange_dirichlet: dict = field(default_factory=dict)
    proof: str = ""
    entry: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_entry(cls, entry: dict) -> EquilibriumSet:
        return cls(entry["kind"], entry["dimension"], entry["point"], list(entry["equations"]),
                   entry["verdict"], entry["reason"], entry["characteristic_polynomial"],
                   entry["zero_roots"], list(entry["regions"]),
                   dict(entry["lagrange_dirichlet"]), str(entry.get("proof", "")), dict(entry))


@dataclass
class Equilibria:
    """What ``cdyn equilibria`` found for one spec.

    Attributes
    ----------
    sets : list of EquilibriumSet
    notes : list of str
        Caveats of the whole search (e.g. the symbolic solve timed out).
    document : dict
        The published JSON document (``cdyn equilibria --json``).
    """

    sets: list[EquilibriumSet]
    notes: list[str]
    document: dict
    _internal: dict = field(repr=False, default_factory=dict)
    _spec: Spec | None = field(repr=False, default=None)

    def table(self) -> str:
        """The text table ``cdyn equilibria`` prints."""
        from cdyn.engine.analysis.classify import format_table

        return format_table(self._internal, self.notes)

    def write(self, path: str | os.PathLike) -> None:
        """Write the document: JSON (``.json``) or HDF5 (``.h5``), atomically.

        Raises
        ------
        UsageError
            Another suffix, or an unwritable path.
        """
        from cdyn.engine.analysis.classify import write

        write(self._internal, self.notes, Path(path), self._spec)

    def __len__(self) -> int:
        return len(self.sets)

    def __getitem__(self, index: int) -> EquilibriumSet:
        return self.sets[index]


def equilibria(spec: SpecLike, overrides: Mapping[str, OverrideValue] | None = None, *,
               output: str | os.PathLike | None = None,
               warn: WarnFn | None = None, verify: bool = False,
               verify_horizon: float | None = None) -> Equilibria:
    """Find all equilibrium sets of an autonomous spec and classify them.

    Parameters
    ----------
    spec : path or Spec
    overrides : mapping, optional
        Parameter values (``--set``); only with a spec given as a path.
    output : path, optional
        Also write the document there (``-o``: ``.json`` or ``.h5``).
    verify : bool
        ``--verify``: add each set's ``evidence`` (perturbed runs; see docs/stability.md).
    verify_horizon : float, optional
        ``--verify-horizon``: the horizon of every perturbed run (implies ``verify``).

    Raises
    ------
    SpecError
        A time-dependent system (equilibria need M, Q, phi, psi free of t), a bad spec.
    """
    from cdyn.engine.analysis.classify import analyze, public

    if verify_horizon is not None and not math.isfinite(verify_horizon):
        from cdyn.engine.errors import UsageError

        raise UsageError(f"--verify-horizon: must be a finite number, got {verify_horizon}")
    loaded = as_spec(spec, overrides, warn)
    refuse_input_as_output(output, [loaded.source], "-o")  # before the search, not after
    options = None
    if verify or verify_horizon is not None:
        from cdyn.engine.analysis.verify import HORIZON_CAP_MULTIPLE, VerifyOptions
        from cdyn.engine.errors import UsageError

        if verify_horizon is not None and not verify_horizon > 0:
            raise UsageError(f"--verify-horizon: must be a positive time, got "
                             f"{verify_horizon}")
        # Every perturbed run integrates to the horizon: an enormous one (1e308) ran each
        # run into its own step and wall-time budgets, and the command into minutes.
        span = float(loaded.simulate.t_end) - float(loaded.simulate.t_start)
        if verify_horizon is not None and verify_horizon > HORIZON_CAP_MULTIPLE * span:
            raise UsageError(
                f"--verify-horizon: {verify_horizon:g} is more than {HORIZON_CAP_MULTIPLE:g} x "
                f"the spec's time scale simulate.t_end - t_start = {span:g} (at most "
                f"{HORIZON_CAP_MULTIPLE * span:g}); for a longer study raise simulate.t_end")
        options = VerifyOptions(horizon=verify_horizon)
    doc, notes = analyze(loaded, options)
    found = Equilibria([], list(notes), public(doc), doc, loaded)
    found.sets = [EquilibriumSet.from_entry(e) for e in found.document["sets"]]
    if output is not None:
        found.write(output)
    return found
