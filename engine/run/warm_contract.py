"""The warm run's contract: what a warm ``cdyn run`` may read of its spec and its model.

A warm run (:mod:`cdyn.engine.run.warm`) has no parsed spec and no derived model: a
:class:`WarmSpec` and a :class:`WarmModel` hold what the run reads of them, filled from
the run manifest. :data:`SPEC_CONTRACT` and :data:`MODEL_CONTRACT` name those attributes,
once. Reading any other attribute is a *miss*: its name is recorded (``"spec.x"``,
``"model.y"``, in the order first read) and the full
:class:`~cdyn.engine.spec.document.Spec` or
:class:`~cdyn.engine.numeric.lambdified.LambdifiedModel` is derived from the same spec
text to answer it. The run is then a cold run (the same result, not faster), and says so:
:func:`warm_info` gives the result's ``solver`` attributes ``warm`` and ``warm_misses``
(docs/results-format.md). With the environment variable ``CDYN_WARM_STRICT=1`` a miss
raises :class:`WarmContractError` instead (tests/run/test_warm_contract.py runs every kind
of shipped spec warm so: a new attribute read on the compiled path must join the manifest
and the contract).

Some runs miss by design, and are cold runs: the Python backend (its lambdified functions
and its own initial state), the term derivatives of Radau's analytic Jacobian that the
library has no C translation of.

Imported by a warm run and by the run engine: no sympy, no YAML at module level.
"""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.spec.body_layout import BodyLayout
from cdyn.engine.spec.options import OutputOptions, SimulateOptions

if TYPE_CHECKING:
    from cdyn.engine.spec.document import Spec


@dataclasses.dataclass(frozen=True)
class InitialOptions:
    """What a run reads of ``initial:`` once the consistent state is known."""

    consistency: str
    tolerance: float


#: Every attribute a warm run may read of its spec (a :class:`WarmSpec` holds exactly
#: these, from the manifest; ``save`` writes them). Anything else is a miss.
SPEC_CONTRACT = frozenset({
    "source", "text", "name", "description", "coordinates", "parameter_values",
    "simulate", "output", "lines", "warnings", "mass_kind", "mass_defaulted", "initial",
    "units", "constraint_names", "events", "bodies",
    "unilateral"})
#: Every attribute a warm run may read of its model (a :class:`WarmModel` holds exactly
#: these). Anything else is a miss, also what the NumericModel methods it inherits read
#: (``phi`` reads ``position_constraints``, ...): a compiled run calls those on the
#: library's LibraryModel, which holds the library's functions, and reads only this
#: contract of the WarmModel behind it.
MODEL_CONTRACT = frozenset({
    "spec", "n", "h", "u", "m", "coordinates", "is_identity_mass", "parameter_names", "p",
    "invariant_names", "has_term_derivatives", "has_energy", "library_key"})
#: Set to "1" to make a miss raise WarmContractError (the tests' strict mode).
STRICT_ENVIRONMENT = "CDYN_WARM_STRICT"


class WarmContractError(RuntimeError):
    """A warm run read an attribute outside its contract, in strict mode (never raised
    otherwise: the run then derives what it needs)."""


class _Derives:
    """Answers a read of an attribute it does not hold (outside its contract) as a miss:
    the name is recorded in the misses it shares with its run's other warm object, and a
    full object derived on first use answers it (in strict mode WarmContractError is
    raised instead)."""

    #: How misses name this object's attributes ("spec.x", "model.y").
    ROLE = ""

    def _derive(self):
        raise NotImplementedError

    def _full(self):
        full = self.__dict__.get("_full_object")
        if full is None:
            full = self._derive()
            self.__dict__["_full_object"] = full
        return full

    def __getattr__(self, name):
        # Only reached for attributes the warm object does not hold: the contract's are
        # instance attributes (or methods) found before this is asked.
        if name.startswith("__") or name in ("_full_object", "_misses"):
            raise AttributeError(name)
        qualified = f"{self.ROLE}.{name}"
        if os.environ.get(STRICT_ENVIRONMENT) == "1":
            raise WarmContractError(
                f"a warm run read {qualified}, outside its contract "
                f"(cdyn.engine.run.warm_contract.{self.ROLE.upper()}_CONTRACT)")
        misses = self.__dict__["_misses"]
        if qualified not in misses:
            misses.append(qualified)
        return getattr(self._full(), name)

    @property
    def derived(self) -> bool:
        """Whether the full object was needed (and built) in this process."""
        return "_full_object" in self.__dict__


class WarmSpec(_Derives):
    """The fields of a :class:`~cdyn.engine.spec.document.Spec` a compiled run reads
    (:data:`SPEC_CONTRACT`), from a manifest; any other attribute is a miss, answered by
    parsing the spec text in full (same text, same overrides, so the same Spec a cold run
    has)."""

    ROLE = "spec"

    def __init__(self, source: str, text: str, overrides: dict[str, str],
                 default_name: str, doc: dict):
        #: The names of the attributes read outside the contracts, in the order first read
        #: (shared with the run's WarmModel).
        self._misses: list[str] = []
        self.source, self.text = source, text
        self._overrides, self._default_name = dict(overrides), default_name
        self.name = doc["name"]
        self.description = doc["description"]
        self.coordinates = tuple(doc["coordinates"])
        self.parameter_values = {k: float(v) for k, v in doc["parameter_values"].items()}
        self.simulate = SimulateOptions(**doc["simulate"])
        out = dict(doc["output"])
        out["times"] = tuple(out["times"]) if out["times"] is not None else None
        out["include"] = tuple(out["include"])
        self.output = OutputOptions(**out)
        self.lines = {k: int(v) for k, v in doc["lines"].items()}
        self.warnings = tuple(doc["warnings"])
        self.mass_kind, self.mass_defaulted = doc["mass_kind"], bool(doc["mass_defaulted"])
        self.initial = InitialOptions(**doc["initial"])
        self.units = {str(k): str(v) for k, v in doc["units"].items()}
        self._constraint_names = (tuple(doc["holonomic_names"]),
                                  tuple(doc["nonholonomic_names"]))
        #: None: a manifest is never written for a spec with events (run.warm.save).
        self.events = ()
        self.bodies = tuple(BodyLayout.from_doc(b) for b in doc.get("bodies", ()))
        self.unilateral = ()  # nor with unilateral rows (run.warm.save)

    def constraint_names(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The spec's names of its holonomic and nonholonomic rows (as
        :meth:`~cdyn.engine.spec.document.Spec.constraint_names`)."""
        return self._constraint_names

    def _derive(self) -> Spec:
        from cdyn.engine.spec.document import load_spec_text

        return load_spec_text(self.text, self.source, self._overrides, self._default_name)


class WarmModel(_Derives, NumericModel):
    """A :class:`~cdyn.engine.numeric.interface.NumericModel` from a manifest
    (:data:`MODEL_CONTRACT`), evaluated by its compiled library (``library_key``; a compiled
    run reads it through the library's LibraryModel). Any other attribute (a symbolic
    need) is a miss, answered by the full LambdifiedModel derived from the warm spec."""

    ROLE = "model"

    def __init__(self, doc: dict, spec: WarmSpec, library_key: str):
        self._misses = spec._misses
        self.spec = spec
        self.n, self.h, self.u, self.m = (int(doc[k]) for k in ("n", "h", "u", "m"))
        self.coordinates = tuple(spec.coordinates)
        self.is_identity_mass = bool(doc["is_identity_mass"])
        self.parameter_names = tuple(doc["parameter_names"])
        self.p = np.array([spec.parameter_values[k] for k in self.parameter_names],
                          dtype=float)
        self.invariant_names = tuple(doc["invariant_names"])
        self.has_term_derivatives = bool(doc["has_term_derivatives"])
        self.has_energy = bool(doc["has_energy"])
        self.library_key = library_key

    def _derive(self):
        from cdyn.engine.model.system import ConstrainedSystem
        from cdyn.engine.numeric.lambdified import LambdifiedModel

        # The spec's full object, not a miss of the spec: the model's miss is named already.
        return LambdifiedModel(ConstrainedSystem(self.spec._full()))


def warm_info(model: NumericModel) -> dict:
    """The run's ``solver`` fields on the warm-run contract.

    ``warm``: ``"cold"`` (the model was not a manifest's: the spec was parsed and the model
    derived, or reused, in this process), ``"warm"`` (a warm run that read nothing outside
    its contract) or ``"miss: spec.x, model.y"`` (a warm run that read those attributes
    outside it, in the order first read, and derived the full objects to answer them: a
    cold run's result and cost); ``warm_misses``: how many attributes that names.
    """
    if not isinstance(model, WarmModel):
        return {"warm": "cold", "warm_misses": 0}
    misses = model.__dict__["_misses"]
    return {"warm": "miss: " + ", ".join(misses) if misses else "warm",
            "warm_misses": len(misses)}
