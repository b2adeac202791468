"""Registry of formulations: `simulate.formulation` name -> class."""

from cdyn.engine.formulations.base import Formulation
from cdyn.engine.formulations.baumgarte import Baumgarte
from cdyn.engine.formulations.constraint_velocity import ConstraintVelocity
from cdyn.engine.formulations.projection import Projection
from cdyn.engine.formulations.standard import Standard

FORMULATIONS: dict[str, type[Formulation]] = {
    cls.name: cls for cls in (Standard, ConstraintVelocity, Projection, Baumgarte)
}

__all__ = ["FORMULATIONS", "Formulation"]
