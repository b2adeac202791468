"""Formulations: how Eq. (5) becomes a first-order system, and their registry.

Each formulation is one module with a subclass of :class:`~.base.Formulation` (state
layout, right-hand side, what to do after an accepted step), registered in
:data:`FORMULATIONS` under its `simulate.formulation` name. Adding one: write the module,
add the class to the tuple below and its record to ``contract/formulations.py``'s
FORMULATION_RECORDS (docs/architecture.md, "How to add a formulation"); every test
parametrized over the records then runs it. :mod:`.sensitivity` is no formulation of its
own: it wraps one (standard, baumgarte, projection) with forward sensitivities.

May import: errors, spec (options), numeric (the dynamics and initial data).
"""

from cdyn.engine.formulations.base import Formulation
from cdyn.engine.formulations.baumgarte import Baumgarte
from cdyn.engine.formulations.constraint_velocity import ConstraintVelocity
from cdyn.engine.formulations.projection import Projection
from cdyn.engine.formulations.standard import Standard

FORMULATIONS: dict[str, type[Formulation]] = {
    cls.name: cls for cls in (Standard, ConstraintVelocity, Projection, Baumgarte)
}

__all__ = ["FORMULATIONS", "Formulation"]
